"""The Gymnasium env: spaces, check_env, infos, and bit-identity with the Rust env."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rat_locomotion
from rat_locomotion import _native


def test_import_registers_the_env_and_every_engine_is_compiled_in():
    assert rat_locomotion.ENV_ID in gymnasium.registry
    assert set(rat_locomotion.engines()) == {"rapier", "mujoco", "pybullet"}
    assert "planks" in rat_locomotion.terrains()


@pytest.mark.parametrize(
    "action_space,scale,low,high,dim,obs_dim",
    [
        ("hierarchical", "native", 0.0, 1.0, 4, 12),
        ("hierarchical", "authors", -1.0, 1.0, 4, 12),
        ("joint", "native", -1.0, 1.0, 8, 16),
    ],
)
def test_spaces_come_from_the_rust_spec(action_space, scale, low, high, dim, obs_dim, short_env):
    env = gymnasium.make(
        "RatLocomotion-v0", engine="rapier", terrain="flat", env=short_env,
        action_space=action_space, action_scale=scale,
    )
    assert env.action_space.shape == (dim,)
    assert np.all(env.action_space.low == low) and np.all(env.action_space.high == high)
    assert env.observation_space.shape == (obs_dim,)
    assert env.observation_space.dtype == np.float64


@pytest.mark.parametrize("engine", ["rapier", "mujoco", "pybullet"])
def test_check_env_passes(engine, short_env):
    env = rat_locomotion.RatLocomotionEnv(engine=engine, terrain="planks", env=short_env)
    check_env(env, skip_render_check=True)


def test_check_env_passes_in_the_joint_space_and_the_authors_scale(short_env):
    check_env(rat_locomotion.RatLocomotionEnv(env=short_env, action_space="joint"), skip_render_check=True)
    check_env(rat_locomotion.RatLocomotionEnv(env=short_env, action_scale="authors"), skip_render_check=True)


def test_info_carries_the_named_reward_terms_and_the_termination_reason(short_env):
    env = rat_locomotion.RatLocomotionEnv(engine="rapier", terrain="flat", env=short_env)
    obs, info = env.reset(seed=4)
    assert info["seed"] == 4 and info["physics_steps"] == 60
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(np.ones(4))
        steps += 1
        terms = info["reward_terms"]
        assert set(terms) == {"forward_velocity", "termination_penalty"}
        assert reward == terms["forward_velocity"] + terms["termination_penalty"]
        # The observation carries the step's reward (eq. 12: a_t, i_C, r, v, w).
        assert obs[5] == reward
        assert info["termination"] in (None, "fell", "diverged")
        assert info["sim_time_s"] > 0.0 and isinstance(info["passed"], bool)
        if terminated or truncated:
            break
    # The trot walks forward on flat ground without falling for 6 clusters.
    assert truncated and not terminated and steps == 6
    assert info["termination"] is None
    assert 0.005 < info["distance_m"] < 0.5


def test_a_fall_is_reported_as_fell():
    # A fall height above the standing IMU height ends the first step as a fall.
    import re
    from conftest import short_env_toml

    text = re.sub(r"(?m)^fall_height_m = [0-9.]+", "fall_height_m = 0.2", short_env_toml())
    env = rat_locomotion.RatLocomotionEnv(engine="rapier", terrain="flat", env=text)
    env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(np.ones(4))
    assert terminated and not truncated
    assert info["termination"] == "fell"
    assert info["reward_terms"]["termination_penalty"] == -1.0


def test_bad_actions_raise_typed_errors(short_env):
    env = rat_locomotion.RatLocomotionEnv(env=short_env)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.ones(3))
    with pytest.raises(rat_locomotion.RatError, match="range|1.5"):
        env.step(np.full(4, 1.5))
    with pytest.raises(rat_locomotion.RatError):
        rat_locomotion.RatLocomotionEnv(terrain="no-such-terrain")
    with pytest.raises(ValueError, match="action_scale"):
        rat_locomotion.RatLocomotionEnv(action_scale="other")


def _actions(n, dim, seed, low=0.0):
    rng = np.random.default_rng(seed)
    return rng.uniform(low, 1.0, size=(n, dim))


@pytest.mark.parametrize("engine", ["rapier", "mujoco", "pybullet"])
def test_an_episode_through_python_is_bit_identical_to_the_rust_env(engine):
    # The shipped env spec (200 RL steps; 40 of them here), random actions, seed 11.
    steps = 40
    acts = _actions(steps, 4, 5)
    ref_obs, ref_rew, ref_term, ref_trunc = _native.reference_rollout(
        engine, "planks", 11, acts, steps
    )
    env = gymnasium.make("RatLocomotion-v0", engine=engine, terrain="planks")
    obs, _ = env.reset(seed=11)
    assert obs.tobytes() == np.array(ref_obs[0]).tobytes()
    for k in range(len(ref_rew)):
        obs, reward, terminated, truncated, _ = env.step(acts[k])
        assert obs.tobytes() == np.array(ref_obs[k + 1]).tobytes(), f"step {k}"
        assert reward == ref_rew[k] and terminated == ref_term[k] and truncated == ref_trunc[k]


def test_the_authors_scale_maps_minus_one_one_onto_the_rust_range():
    acts = _actions(10, 4, 2, low=-1.0)
    ref_obs, ref_rew, _, _ = _native.reference_rollout("rapier", "flat", 3, (acts + 1) / 2, 10)
    env = rat_locomotion.RatLocomotionEnv(terrain="flat", action_scale="authors")
    env.reset(seed=3)
    for k in range(10):
        obs, reward, *_ = env.step(acts[k])
        assert obs.tobytes() == np.array(ref_obs[k + 1]).tobytes()
        assert reward == ref_rew[k]


def test_the_joint_space_is_bit_identical_too():
    acts = _actions(30, 8, 9, low=-1.0)
    ref_obs, ref_rew, _, _ = _native.reference_rollout(
        "mujoco", "flat", 2, acts, 30, action_space="joint"
    )
    env = rat_locomotion.RatLocomotionEnv(engine="mujoco", terrain="flat", action_space="joint")
    env.reset(seed=2)
    for k in range(30):
        obs, reward, *_ = env.step(acts[k])
        assert obs.tobytes() == np.array(ref_obs[k + 1]).tobytes()
        assert reward == ref_rew[k]


def test_resets_without_a_seed_follow_the_first_seed(short_env):
    a = rat_locomotion.RatLocomotionEnv(env=short_env, seed=21)
    b = rat_locomotion.RatLocomotionEnv(env=short_env)
    oa, ia = a.reset()
    ob, ib = b.reset(seed=21)
    assert ia["seed"] == 21 and oa.tobytes() == ob.tobytes()
    oa, ia = a.reset()
    assert ia["seed"] == rat_locomotion.next_seed(21)
    # The start noise makes the next episode start elsewhere.
    assert oa.tobytes() != ob.tobytes()


def test_a_spec_file_path_works_like_its_text(tmp_path, short_env):
    p = tmp_path / "env.toml"
    p.write_text(short_env)
    a = rat_locomotion.RatLocomotionEnv(env=str(p))
    b = rat_locomotion.RatLocomotionEnv(env=short_env)
    assert a.rust.max_steps == b.rust.max_steps == 6
    assert a.reset(seed=1)[0].tobytes() == b.reset(seed=1)[0].tobytes()


def test_pybullet_runs_on_this_interpreter_and_mujoco_on_the_venvs_library():
    import sys

    env = rat_locomotion.RatLocomotionEnv(engine="pybullet", terrain="flat")
    env.reset(seed=0)
    # The engine imported pybullet into this interpreter (no second interpreter was started).
    assert "pybullet" in sys.modules
    rat_locomotion.RatLocomotionEnv(engine="mujoco", terrain="flat").reset(seed=0)
    with open("/proc/self/maps") as f:
        libs = {line.split()[-1] for line in f if "libmujoco" in line}
    assert libs and all("/site-packages/mujoco/" in p for p in libs), libs
