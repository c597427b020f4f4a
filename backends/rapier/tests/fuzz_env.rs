//! Fuzzing of the env step on Rapier (stable Rust, proptest with a fixed seed and budget): random
//! env specs and randomised robots inside the specs' bounds, both action spaces, and random
//! action sequences that include the bounds, values beyond them, infinities and NaN. Properties:
//! no panic; every step returns in bounded time, either a typed error (a rejected action, a
//! diverged simulation) or finite observation and reward; a rejected action leaves the episode
//! usable; the episode ends by `max_rl_steps`.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use rat_core::env::Env;
use rat_core::error::EnvError;
use rat_core::randomization::{DomainRandomization, Range};
use rat_core::scene::CompiledScene;
use rat_core::spec::{ActionSpace, EnvSpec, ImuNoiseSpec, Scene, TerrainSpec};
use rat_rapier::RapierBackend;
use std::time::{Duration, Instant};

/// One action component: inside the bounds, at them, beyond them, or not a number.
fn component() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1.0f64..=1.0,
        1 => Just(0.0),
        1 => Just(1.0),
        1 => Just(-1.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e308),
        1 => any::<f64>(),
    ]
}

/// An env spec inside the bounds of `rat_core::limits` (and a range the gait supports).
fn env_spec() -> impl Strategy<Value = EnvSpec> {
    (
        prop::sample::select(vec![ActionSpace::Hierarchical, ActionSpace::Joint]),
        prop::sample::select(vec![4u32, 8, 16]),
        0.5f64..1.0,
        0.0f64..0.05,
        0.0f64..0.3,
        0u32..8,
        0.0f64..0.005,
        0.8f64..1.0,
        0u32..200,
    )
        .prop_map(
            |(space, n_div, freq, vel_std, gyro_std, latency, pos, radius, settle)| {
                let mut e = EnvSpec::shipped();
                e.action_space = space;
                e.gait.n_div = n_div;
                e.gait.timing = rat_core::spec::CycleTiming::AuthorsCode { frequency_hz: freq };
                e.episode.imu = ImuNoiseSpec {
                    velocity_std_mps: vel_std,
                    gyro_std_radps: gyro_std,
                    latency_steps: latency,
                };
                e.episode.init_noise.position_xy_m = pos;
                e.curves.radius_scale = radius;
                e.episode.settle_steps = settle;
                e.episode.max_rl_steps = 12;
                e
            },
        )
}

#[test]
fn random_specs_and_actions_never_panic_and_every_step_is_bounded() {
    let strategy = (
        env_spec(),
        prop::sample::select(vec!["flat", "planks", "logs"]),
        0.5f64..2.0,
        0.5f64..2.0,
        any::<u64>(),
        prop::collection::vec(prop::collection::vec(component(), 8), 1..16),
    );
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: 24,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[9; 32]),
    );
    runner
        .run(&strategy, |(spec, terrain, mass, kp, seed, actions)| {
            let base = Scene {
                robot: rat_core::spec::RobotSpec::shipped(),
                terrain: TerrainSpec::named(terrain).unwrap(),
            };
            let dr = DomainRandomization {
                mass_scale: Range::new(mass.min(1.0), mass.max(1.0)),
                kp_scale: Range::new(kp.min(1.0), kp.max(1.0)),
                ..DomainRandomization::default()
            };
            // The ranges lie inside the bounds, so every sample must be a valid scene.
            dr.validate_for(&base).unwrap();
            let (scene, _) = dr.sample(&base, spec.episode.imu, seed).unwrap();
            let Ok(compiled) = CompiledScene::new(scene, spec.clone()) else {
                // A gait the time cluster rejects (eq. 9) is a typed error: fine.
                return Ok(());
            };
            let backend = RapierBackend::new(&compiled).unwrap();
            let mut env = Env::new(backend, &compiled);
            env.reset(seed).unwrap();
            let dim = spec.action_space.action_dim();
            let mut ended = false;
            for a in &actions {
                let t0 = Instant::now();
                let r = env.step(&a[..dim]);
                prop_assert!(
                    t0.elapsed() < Duration::from_secs(10),
                    "a step took {:?}",
                    t0.elapsed()
                );
                match r {
                    Ok(out) => {
                        prop_assert!(!ended, "a step after the episode ended succeeded");
                        prop_assert!(out.reward.is_finite(), "reward {}", out.reward);
                        prop_assert!(
                            out.observation.iter().all(|v| v.is_finite()),
                            "observation {:?}",
                            out.observation
                        );
                        ended = out.terminated || out.truncated;
                    }
                    Err(
                        EnvError::ActionNotFinite { .. }
                        | EnvError::ActionOutOfRange { .. }
                        | EnvError::ActionLength { .. },
                    ) => {
                        let (lo, hi) = spec.action_space.action_bounds();
                        prop_assert!(
                            a[..dim]
                                .iter()
                                .any(|v| !(v.is_finite() && *v >= lo && *v <= hi))
                        );
                    }
                    Err(EnvError::NeedsReset) => prop_assert!(ended),
                    // A diverged simulation ends the episode with a typed error.
                    Err(EnvError::Backend(_)) => ended = true,
                    Err(e) => prop_assert!(false, "unexpected error {e}"),
                }
            }
            Ok(())
        })
        .unwrap();
}
