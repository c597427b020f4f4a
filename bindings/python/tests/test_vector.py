"""The vector env: Gymnasium 1.x next-step autoreset, bit-identity with single envs, PyBullet in
worker processes."""

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import rat_locomotion
from rat_locomotion import RatLocomotionEnv, RatLocomotionVectorEnv, next_seed


def _single_episode(engine, short_env, seed, actions):
    """Observations, rewards and flags of one single-env episode (reset obs first)."""
    env = RatLocomotionEnv(engine=engine, terrain="flat", env=short_env)
    obs, _ = env.reset(seed=seed)
    out = [(obs, 0.0, False, False)]
    for a in actions:
        obs, r, te, tr, _ = env.step(a)
        out.append((obs, r, te, tr))
        if te or tr:
            break
    return out


def test_metadata_declares_next_step_autoreset(short_env):
    v = RatLocomotionVectorEnv(2, env=short_env)
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert v.observation_space.shape == (2, 12) and v.action_space.shape == (2, 4)


@pytest.mark.parametrize("engine", ["rapier", "pybullet"])
def test_next_step_autoreset_matches_single_envs_bit_for_bit(engine, short_env):
    n, steps = 2, 6  # episodes of 6 RL steps: truncated at the 6th
    v = RatLocomotionVectorEnv(n, engine=engine, terrain="flat", env=short_env)
    obs, infos = v.reset(seed=100)
    assert list(infos["seed"]) == [100, 101]
    rng = np.random.default_rng(0)
    acts = rng.uniform(0.0, 1.0, size=(steps + 2, n, 4))
    ref = [_single_episode(engine, short_env, 100 + i, acts[:steps, i]) for i in range(n)]
    for i in range(n):
        assert obs[i].tobytes() == ref[i][0][0].tobytes()
    for k in range(steps):
        obs, rew, term, trunc, infos = v.step(acts[k])
        for i in range(n):
            o, r, te, tr = ref[i][k + 1]
            assert obs[i].tobytes() == o.tobytes() and rew[i] == r
            assert term[i] == te and trunc[i] == tr
    # The 6th step truncated every env: its observation is the episode's last one.
    assert trunc.all() and not term.any()
    assert infos["_distance_m"].all()
    # Next step: the actions are ignored, every env is reset with the next seed of its sequence.
    obs, rew, term, trunc, infos = v.step(acts[steps])
    assert not term.any() and not trunc.any()
    assert (rew == 0.0).all()
    assert list(infos["seed"]) == [next_seed(100), next_seed(101)]
    assert "distance_m" not in infos
    for i in range(n):
        fresh = RatLocomotionEnv(engine=engine, terrain="flat", env=short_env)
        first, _ = fresh.reset(seed=next_seed(100 + i))
        assert obs[i].tobytes() == first.tobytes()
    # And the step after that steps the new episode.
    obs, rew, term, trunc, infos = v.step(acts[steps + 1])
    assert infos["_distance_m"].all() and (infos["rl_step"] == 1).all()


def test_each_env_continues_its_own_seed_sequence():
    from conftest import short_env_toml

    v = RatLocomotionVectorEnv(2, env=short_env_toml(max_rl_steps=3))
    v.reset(seed=[7, 9])
    for _ in range(3):
        *_, trunc, _ = v.step(np.ones((2, 4)))
    assert trunc.all()
    obs, rew, term, trunc, infos = v.step(np.ones((2, 4)))
    assert list(infos["seed"]) == [next_seed(7), next_seed(9)]
    # reset(seed=None) continues each env's sequence.
    _, infos = v.reset()
    assert list(infos["seed"]) == [next_seed(next_seed(7)), next_seed(next_seed(9))]


def test_a_terminated_env_resets_on_the_next_step_while_the_other_goes_on():
    import re
    from conftest import short_env_toml

    # A fall height above the standing IMU height: every env falls in its first step.
    text = re.sub(r"(?m)^fall_height_m = [0-9.]+", "fall_height_m = 0.2", short_env_toml())
    v = RatLocomotionVectorEnv(2, env=text)
    v.reset(seed=0)
    obs, rew, term, trunc, infos = v.step(np.ones((2, 4)))
    assert term.all()  # both below 0.2 m: both fall
    assert list(infos["termination"]) == ["fell", "fell"]
    obs, rew, term, trunc, infos = v.step(np.ones((2, 4)))
    assert (rew == 0.0).all() and not term.any()
    assert infos["_seed"].all()


def test_gymnasium_make_vec_uses_the_rust_vector_env(short_env):
    v = gymnasium.make_vec("RatLocomotion-v0", num_envs=2, vectorization_mode="vector_entry_point",
                           env=short_env)
    assert isinstance(v.unwrapped, RatLocomotionVectorEnv)
    obs, _ = v.reset(seed=1)
    assert obs.shape == (2, 12)
