"""K Rust envs stepped on K Rust threads as a ``gymnasium.vector.VectorEnv``."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from .env import action_box, to_rust_action


class RatLocomotionVectorEnv(VectorEnv):
    """``num_envs`` Rust envs of one scene, stepped in parallel on Rust threads with the GIL
    released (PyBullet: one worker process per env).

    Autoreset is Gymnasium 1.x's default, ``AutoresetMode.NEXT_STEP``: the step that ends an
    episode returns its last observation with ``terminated``/``truncated`` set; the next ``step``
    ignores that env's action, resets it (seed ``next_seed(previous seed)``) and returns the new
    episode's first observation with reward 0 and both flags false.

    ``reset(seed=s)`` seeds env ``i`` with ``s + i`` (a list gives one seed per env); without a
    seed, the first reset uses the constructor's ``seed`` (else drawn), later ones continue each
    env's sequence. Arguments as :class:`rat_locomotion.RatLocomotionEnv`.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 2,
        engine: str = "rapier",
        terrain: str = "flat",
        robot: str | None = None,
        env: str | None = None,
        seed: int | None = None,
        action_space: str | None = None,
        action_scale: str = "native",
    ) -> None:
        self._rust = _native.RustVecEnv(num_envs, engine, terrain, robot, env, action_space)
        self.num_envs = num_envs
        self._space = self._rust.action_space
        self._scale = action_scale
        self.single_action_space = action_box(
            self._space, self._rust.action_bounds, self._rust.action_dim, action_scale
        )
        self.single_observation_space = spaces.Box(
            low=-np.inf, high=np.inf, shape=(self._rust.observation_dim,), dtype=np.float64
        )
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._first_seed = seed
        self._seeds: list[int] | None = None

    def _reset_seeds(self, seed: int | list[int | None] | None) -> list[int]:
        n = self.num_envs
        if seed is None and self._seeds is None and self._first_seed is not None:
            seed = self._first_seed
        if isinstance(seed, (int, np.integer)):
            return [int(seed) + i for i in range(n)]
        if seed is None:
            seed = [None] * n
        if len(seed) != n:
            raise ValueError(f"seed: {len(seed)} seeds for {n} envs")
        out = []
        for i, s in enumerate(seed):
            if s is not None:
                out.append(int(s))
            elif self._seeds is not None:
                out.append(_native.next_seed(self._seeds[i]))
            else:
                out.append(int(self.np_random.integers(0, 2**63 - 1)))
        return out

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if isinstance(seed, (int, np.integer)):
            self._np_random, self._np_random_seed = np.random.default_rng(int(seed)), int(seed)
        seeds = self._reset_seeds(seed)
        obs = np.empty((self.num_envs, self._rust.observation_dim), dtype=np.float64)
        infos_list = self._rust.reset(seeds, obs)
        self._seeds = seeds
        infos: dict[str, Any] = {}
        for i, d in enumerate(infos_list):
            infos = self._add_info(infos, d, i)
        return obs, infos

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        a = to_rust_action(actions, self._space, self._scale)
        obs = np.empty((self.num_envs, self._rust.observation_dim), dtype=np.float64)
        rewards = np.empty(self.num_envs, dtype=np.float64)
        term, trunc, infos_list = self._rust.step(a, obs, rewards)
        infos: dict[str, Any] = {}
        for i, (kind, d) in enumerate(infos_list):
            if kind == "reset" and self._seeds is not None:
                self._seeds[i] = d["seed"]
            infos = self._add_info(infos, d, i)
        return obs, rewards, np.array(term, dtype=bool), np.array(trunc, dtype=bool), infos
