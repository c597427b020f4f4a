"""Stable-Baselines3 PPO on the Gymnasium env (runs when the optional SB3 set is installed:
``RAT_PYTHON_SB3=1 scripts/setup-venv.sh``; skipped otherwise)."""

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")

import gymnasium  # noqa: E402

import rat_locomotion  # noqa: E402,F401


def test_a_short_sb3_ppo_run_trains_with_finite_losses_and_returns():
    torch.set_num_threads(1)
    env = gymnasium.make("RatLocomotion-v0", engine="rapier", terrain="flat", action_scale="authors")
    model = sb3.PPO("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=2, seed=0, device="cpu",
                    verbose=0)
    model.learn(total_timesteps=512)
    logs = model.logger.name_to_value
    for key in ("train/value_loss", "train/policy_gradient_loss", "train/entropy_loss"):
        assert math.isfinite(logs[key]), key
    # The trained policy acts inside the action space and walks without absurd returns: the
    # forward-velocity reward of one cluster is K_vel * v with |v| well below 1 m/s.
    obs, _ = env.reset(seed=0)
    total = 0.0
    for _ in range(20):
        a, _ = model.predict(obs, deterministic=True)
        assert env.action_space.contains(np.asarray(a, dtype=np.float64))
        obs, r, te, tr, _ = env.step(a)
        assert abs(r) < 4.0 + 1.0
        total += r
        if te or tr:
            break
    assert math.isfinite(total)
