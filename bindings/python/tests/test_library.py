"""Policies, evaluation and the Rust trainer from Python."""

import math

import numpy as np

import rat_locomotion
from rat_locomotion import Policy, RatLocomotionEnv


def test_a_shipped_policy_acts_in_the_bounds_and_deterministically(root):
    p = Policy.load(root / "models/policies/planks/policy.json")
    assert p.action_space == "hierarchical"
    assert "max_rl_steps" in p.env_toml
    env = RatLocomotionEnv(engine="mujoco", terrain="planks", env=p.env_toml)
    obs, _ = env.reset(seed=0)
    total = 0.0
    for _ in range(20):
        a = p.act(obs)
        assert a.shape == (4,) and np.all((a >= 0.0) & (a <= 1.0))
        assert a.tobytes() == p.act(obs).tobytes()
        obs, r, te, tr, info = env.step(a)
        total += r
        if te or tr:
            break
    # The planks policy walks forward on its own engine.
    assert info["distance_m"] > 0.02 and math.isfinite(total)


def test_evaluate_returns_the_cli_rows():
    rows = rat_locomotion.evaluate("rapier", "flat", ["trot"], episodes=2, rl_steps=10)
    assert len(rows) == 1
    row = rows[0]
    assert row["policy"] == "trot" and row["episodes"] == 2
    assert len(row["per_episode"]) == 2 and [e["seed"] for e in row["per_episode"]] == [0, 1]
    assert 0.0 <= row["pass_rate"] <= 1.0 and row["mean_distance_m"] > 0.0


def test_the_rust_trainer_runs_and_returns_its_progress(tmp_path):
    out = tmp_path / "run"
    s = rat_locomotion.train("rapier", "flat", rl_steps=64, seed=3, envs=1, out=out,
                             config=None)
    assert s["rl_steps"] >= 64 and s["seed"] == 3
    assert (out / "policy.json").is_file() and (out / "checkpoint.json").is_file()
    assert len(s["progress"]) == s["updates"]
    assert all(math.isfinite(float(r["rl_steps"])) for r in s["progress"])
    # The policy it wrote loads and acts.
    p = Policy.load(out / "policy.json")
    assert p.act(np.zeros(12)).shape == (4,)
