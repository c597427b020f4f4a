"""The library's own pieces: policy files, the Rust PPO trainer, evaluation, transfer, gap
attribution; each
returns plain Python data (dicts, lists, numpy arrays)."""

from __future__ import annotations

import csv
import json
import os
from typing import Any, Sequence

import numpy as np

from . import _native


class Policy:
    """A trained policy (``policy.json``), acting deterministically in the Rust env's bounds."""

    def __init__(self, native: _native.Policy) -> None:
        self._native = native
        self.action_space: str = native.action_space
        self.action_dim = 4 if self.action_space == "hierarchical" else 8

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "Policy":
        """Loads ``path`` (e.g. ``models/policies/planks/policy.json``)."""
        return cls(_native.Policy.load(os.fspath(path)))

    @property
    def env_toml(self) -> str:
        """The env spec the policy was trained in (TOML text: pass it as ``env=``)."""
        return self._native.env_toml

    @property
    def trained(self) -> dict[str, Any]:
        """Training provenance (engine, terrain, RL steps, seed...)."""
        return json.loads(self._native.trained_json())

    def act(self, obs: Any) -> np.ndarray:
        """The action (float64 array) for one observation."""
        o = np.ascontiguousarray(obs, dtype=np.float64)
        out = np.empty(self.action_dim, dtype=np.float64)
        self._native.act_into(o, out)
        return out


def train(
    engine: str,
    terrain: str,
    rl_steps: int,
    seed: int,
    envs: int,
    out: str | os.PathLike[str],
    config: str | os.PathLike[str] | None = None,
    robot: str | None = None,
    env: str | None = None,
    action_space: str | None = None,
    resume: bool = False,
) -> dict[str, Any]:
    """Trains with the Rust PPO trainer exactly as ``rat-bench train`` (same files in ``out``);
    returns the ``--json`` summary with ``"progress"``: the rows of ``progress.csv`` as dicts."""
    summary = json.loads(
        _native.train_json(
            engine, terrain, int(rl_steps), int(seed), int(envs), os.fspath(out),
            None if config is None else os.fspath(config), robot, env, action_space, resume,
        )
    )
    with open(os.path.join(os.fspath(out), "progress.csv"), newline="") as f:
        summary["progress"] = [
            {k: _number(v) for k, v in row.items()} for row in csv.DictReader(f)
        ]
    return summary


def _number(v: str) -> Any:
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return v


def evaluate(
    engine: str,
    terrain: str,
    policies: Sequence[str],
    episodes: int = 10,
    first_seed: int = 0,
    rl_steps: int | None = None,
    threads: int = 1,
    robot: str | None = None,
    env: str | None = None,
) -> list[dict[str, Any]]:
    """``rat-bench evaluate --json``: one dict per policy (``"trot"``, files, run directories)."""
    return json.loads(
        _native.evaluate_json(
            engine, terrain, list(policies), episodes, first_seed, rl_steps, threads, robot, env
        )
    )


def transfer(
    out: str | os.PathLike[str],
    engines: Sequence[str],
    terrains: Sequence[str],
    policies: Sequence[str] | None = None,
    episodes: int = 10,
    threads: int = 1,
    no_trot: bool = False,
    robot: str | None = None,
    env: str | None = None,
) -> dict[str, Any]:
    """``rat-bench transfer``: writes its report files into ``out`` and returns the report."""
    args = transfer_args(engines, terrains, policies, episodes, threads, no_trot, robot, env)
    return json.loads(_native.transfer_json(os.fspath(out), args))


def attribute(
    policy: str,
    from_engine: str,
    to_engine: str,
    terrain: str,
    episodes: int = 10,
    first_seed: int = 0,
    rl_steps: int | None = None,
    threads: int = 1,
    factors: Sequence[str] | None = None,
    robot: str | None = None,
    from_robot: str | None = None,
    to_robot: str | None = None,
    env: str | None = None,
    sweep_scales: Sequence[float] | None = None,
    out: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """``rat-bench attribute``: each factor's Shapley share of the policy's gap between two
    configurations (engine and robot spec); writes the CLI's files into ``out`` if given and
    returns the report (``attribution.json``)."""
    return json.loads(_native.attribute_json(
        policy, from_engine, to_engine, terrain, int(episodes), int(first_seed), rl_steps,
        int(threads), None if factors is None else list(factors), robot, from_robot, to_robot,
        env, None if sweep_scales is None else [float(x) for x in sweep_scales],
        None if out is None else os.fspath(out)))


def transfer_args(
    engines: Sequence[str],
    terrains: Sequence[str],
    policies: Sequence[str] | None = None,
    episodes: int = 10,
    threads: int = 1,
    no_trot: bool = False,
    robot: str | None = None,
    env: str | None = None,
) -> dict[str, Any]:
    """The arguments of a transfer report as the extension takes them."""
    return {
        "engines": ",".join(engines),
        "terrains": list(terrains),
        "policies": None if policies is None else [os.fspath(p) for p in policies],
        "episodes": int(episodes),
        "threads": int(threads),
        "no_trot": bool(no_trot),
        "robot": robot,
        "env": env,
    }
