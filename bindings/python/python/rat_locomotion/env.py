"""The Gymnasium env over one Rust env (``rat_core::env::Env``)."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _native

ACTION_SCALES = ("native", "authors")


def action_box(space: str, bounds: tuple[float, float], dim: int, action_scale: str) -> spaces.Box:
    """The action space: the Rust env's bounds, or ``[-1, 1]`` for ``action_scale="authors"``."""
    if action_scale not in ACTION_SCALES:
        raise ValueError(f"action_scale = {action_scale!r}: expected one of {ACTION_SCALES}")
    low, high = (-1.0, 1.0) if action_scale == "authors" else bounds
    return spaces.Box(low=low, high=high, shape=(dim,), dtype=np.float64)


def to_rust_action(action: Any, space: str, action_scale: str) -> np.ndarray:
    """The action in the Rust env's bounds (float64, C-contiguous): ``(x + 1) / 2`` for the
    hierarchical space with ``action_scale="authors"``, unchanged otherwise (no copy when the
    action already is a float64 array)."""
    a = np.ascontiguousarray(action, dtype=np.float64)
    if action_scale == "authors" and space == "hierarchical":
        a = (a + 1.0) * 0.5
    return a


class RatLocomotionEnv(gymnasium.Env):
    """One Rust env as a ``gymnasium.Env``.

    Args:
        engine: ``"rapier"`` (default), ``"mujoco"`` or ``"pybullet"`` (in this interpreter).
        terrain: a shipped terrain (``flat``, ``planks``, ``uphill``, ``logs``, ``stairs``), a
            terrain file or TOML text.
        robot, env: a spec file, TOML text, or ``None`` for the shipped robot / env spec.
        seed: the seed of the first ``reset()`` without a seed (default: drawn from the
            ``np_random`` Gymnasium seeds). Later resets without a seed use
            ``next_seed(previous)``, so a run repeats from its first seed.
        action_space: ``None`` (the env spec's), ``"hierarchical"`` or ``"joint"``.
        action_scale: ``"native"``: actions in the Rust env's bounds (hierarchical ``[0, 1]^4``,
            joint ``[-1, 1]^8``); ``"authors"``: hierarchical actions in ``[-1, 1]^4`` mapped by
            ``(x + 1) / 2``, as the authors' agents act (the joint space is ``[-1, 1]`` either way).

    Observations are float64 arrays of 12 (hierarchical: eq. 12) or 16 (joint) numbers, written
    by Rust straight into a fresh numpy array per call. Rewards are eq. 13's. ``info`` carries the
    Rust ``StepInfo``: ``reward_terms`` (named terms), ``termination`` (``None``, ``"fell"``,
    ``"diverged"``), ``distance_m``, ``passed``, ``sim_time_s`` and more.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        engine: str = "rapier",
        terrain: str = "flat",
        robot: str | None = None,
        env: str | None = None,
        seed: int | None = None,
        action_space: str | None = None,
        action_scale: str = "native",
    ) -> None:
        self._rust = _native.RustEnv(engine, terrain, robot, env, action_space)
        self._space = self._rust.action_space
        self._scale = action_scale
        self.action_space = action_box(
            self._space, self._rust.action_bounds, self._rust.action_dim, action_scale
        )
        self.observation_space = spaces.Box(
            low=-np.inf, high=np.inf, shape=(self._rust.observation_dim,), dtype=np.float64
        )
        self._first_seed = seed
        self._seed: int | None = None
        self.engine = engine
        self.terrain = terrain

    @property
    def rust(self) -> _native.RustEnv:
        """The Rust env (its getters: ``max_steps``, ``timestep_s``, ``physics_steps_per_step``)."""
        return self._rust

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            s = int(seed)
        elif self._seed is not None:
            s = _native.next_seed(self._seed)
        elif self._first_seed is not None:
            s = int(self._first_seed)
        else:
            s = int(self.np_random.integers(0, 2**63 - 1))
        self._seed = s
        obs = np.empty(self._rust.observation_dim, dtype=np.float64)
        info = self._rust.reset(s, obs)
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = to_rust_action(action, self._space, self._scale)
        obs = np.empty(self._rust.observation_dim, dtype=np.float64)
        reward, terminated, truncated, info = self._rust.step(a, obs)
        return obs, reward, terminated, truncated, info
