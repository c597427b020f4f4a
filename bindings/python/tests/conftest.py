"""Shared fixtures: the workspace root and a short-episode env spec with start noise."""

import os
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


def short_env_toml(max_rl_steps: int = 6, settle_steps: int = 60) -> str:
    """The shipped env spec with short episodes and a seeded start noise (so seeds differ)."""
    text = (ROOT / "models" / "env.toml").read_text()
    text = re.sub(r"(?m)^max_rl_steps = \d+", f"max_rl_steps = {max_rl_steps}", text)
    text = re.sub(r"(?m)^settle_steps = \d+", f"settle_steps = {settle_steps}", text)
    text = re.sub(r"(?m)^position_xy_m = [0-9.e-]+", "position_xy_m = 0.003", text)
    text = re.sub(r"(?m)^yaw_rad = [0-9.e-]+", "yaw_rad = 0.02", text)
    text = re.sub(r"(?m)^joint_rad = [0-9.e-]+", "joint_rad = 0.02", text)
    return text


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    return ROOT


@pytest.fixture(scope="session")
def short_env() -> str:
    return short_env_toml()


@pytest.fixture(autouse=True)
def _cwd_root(monkeypatch):
    monkeypatch.chdir(ROOT)
    os.environ.setdefault("RAT_VIEWER_ALLOW_SKIP", "1")
