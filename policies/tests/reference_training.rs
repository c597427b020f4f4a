//! Training is bit-identical to a reference recorded before the crate's refactoring (issue 10).
//!
//! Two short runs on the treadmill test backend with 2 environments and fixed seeds, each covering
//! a different part of the trainer:
//!
//! - `hierarchical`: the hierarchical action space on the planks with a fast treadmill and a fall
//!   height above the planks' tops, so that episodes end both by a fall (terminated) and at the time
//!   limit (truncated); reward scaling and domain randomisation on (every episode rebuilds its
//!   backend through the factory); minibatches of 64 split over 2 threads.
//! - `joint`: the joint action space on flat ground, ReLU networks with PyTorch's uniform
//!   initialisation, a last minibatch smaller than `batch_size`, one thread per minibatch.
//!
//! For each run the reference holds the progress row of every update (wall-clock columns aside)
//! and, at the end, the counters, the policy's parameters and log-stds, the observation normaliser,
//! the reward scaler, the environments' states and the finished episodes. Every number is compared
//! bit for bit with `tests/data/reference-training.json`, which this test wrote from the code before
//! the refactoring (`RAT_WRITE_REFERENCE=1 cargo test -p rat-policies --test reference_training`).
//! Like every determinism guarantee of the crate, the reference holds on the machine and build it
//! was made on (`matrixmultiply` picks its SIMD kernel from the CPU).

use rat_core::engine::{EngineId, FromFn};
use rat_core::randomization::{DomainRandomization, Range};
use rat_core::scene::CompiledScene;
use rat_core::spec::{ActionSpace, EnvSpec, Scene};
use rat_policies::testing::{Treadmill, TreadmillParams};
use rat_policies::{PpoConfig, TrainSetup, Trainer};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::sync::Arc;

fn reference_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/reference-training.json")
}

/// A small network: one or two hidden layers of 8.
fn small_config() -> PpoConfig {
    let mut c = PpoConfig::sb3();
    c.network.policy_hidden = vec![8, 8];
    c.network.value_hidden = vec![8];
    c.n_epochs = 2;
    c.learning_rate = 1e-3;
    c
}

fn hierarchical() -> (TrainSetup, TreadmillParams) {
    let mut config = small_config();
    config.n_steps = 64;
    config.batch_size = 64;
    config.network.log_std_init = -0.5;
    config.reward_norm.enabled = true;
    config.randomization = DomainRandomization {
        mass_scale: Range::new(0.8, 1.2),
        imu_velocity_std_mps: Range::new(0.0, 0.05),
        imu_gyro_std_radps: Range::new(0.0, 0.1),
        imu_latency_steps: Range::new(0.0, 3.0),
        ..DomainRandomization::default()
    };
    let mut env_spec = EnvSpec::shipped();
    env_spec.episode.max_rl_steps = 30;
    env_spec.episode.settle_steps = 30;
    // The planks' tops are 0.01 m high: the standing treadmill (0.064 m) "falls" on the first one.
    env_spec.episode.fall_height_m = 0.06;
    // Twice the default speed, so that some episodes reach the first plank (0.25 m) in time.
    let d = TreadmillParams::default();
    let params = TreadmillParams {
        gains: d.gains.map(|g| 2.0 * g),
        costs: d.costs.map(|c| 2.0 * c),
        ..d
    };
    let setup = TrainSetup {
        scene: Scene::shipped("planks").unwrap(),
        env_spec,
        config,
        seed: 20_260_417,
        num_envs: 2,
    };
    (setup, params)
}

fn joint() -> (TrainSetup, TreadmillParams) {
    let mut config = small_config().for_action_space(ActionSpace::Joint);
    config.n_steps = 48;
    config.batch_size = 40;
    config.network.policy_hidden = vec![8];
    config.network.ortho_init = false;
    config.network.activation = serde_json::from_value(json!("relu")).unwrap();
    let mut env_spec = EnvSpec::shipped();
    env_spec.action_space = ActionSpace::Joint;
    // One time cluster: episodes of 47 joint-space RL steps.
    env_spec.episode.max_rl_steps = 1;
    env_spec.episode.settle_steps = 30;
    let setup = TrainSetup {
        scene: Scene::shipped("flat").unwrap(),
        env_spec,
        config,
        seed: 7,
        num_envs: 2,
    };
    (setup, TreadmillParams::default())
}

/// Trains `updates` updates and records every number the reference compares.
fn record(setup: TrainSetup, params: TreadmillParams, updates: usize) -> Value {
    let mut t = Trainer::new(
        setup,
        Arc::new(FromFn::new(
            EngineId::Custom("treadmill"),
            move |_: &CompiledScene| Ok(Treadmill::new(params)),
        )),
    )
    .unwrap();
    for _ in 0..updates {
        t.iterate().unwrap();
    }
    let rows: Vec<Value> = t
        .history()
        .iter()
        .map(|r| {
            json!({
                "update": r.update,
                "rl_steps": r.rl_steps,
                "physics_steps": r.physics_steps,
                "episodes": r.episodes,
                "mean_return": r.mean_return,
                "std_return": r.std_return,
                "mean_distance_m": r.mean_distance_m,
                "mean_episode_length": r.mean_episode_length,
                "pass_rate": r.pass_rate,
                "policy_std": r.policy_std,
                "policy_loss": r.policy_loss,
                "value_loss": r.value_loss,
                "entropy_loss": r.entropy_loss,
                "approx_kl": r.approx_kl,
                "clip_fraction": r.clip_fraction,
                "explained_variance": r.explained_variance,
                "grad_norm": r.grad_norm,
            })
        })
        .collect();
    let c = t.counters();
    let p = t.policy();
    let n = p.normalizer();
    let ck = t.checkpoint();
    let scaler = ck
        .reward_scaler
        .as_ref()
        .map(|s| json!({ "returns": s.returns, "mean": s.mean, "var": s.var, "count": s.count }));
    let envs: Vec<Value> = ck
        .envs
        .iter()
        .map(|e| {
            json!({
                "episode": e.episode,
                "episode_length": e.episode_length,
                "episode_return": e.episode_return,
                "observation": e.observation,
            })
        })
        .collect();
    let episodes: Vec<Value> = ck
        .recent_episodes
        .iter()
        .map(|e| {
            json!({
                "env": e.env,
                "episode": e.episode,
                "episode_return": e.episode_return,
                "length": e.length,
                "distance_m": e.distance_m,
                "passed": e.passed,
                "terminated": e.terminated,
            })
        })
        .collect();
    json!({
        "history": rows,
        "counters": {
            "rl_steps": c.rl_steps,
            "physics_steps": c.physics_steps,
            "updates": c.updates,
            "episodes": c.episodes,
        },
        "log_std": p.log_std(),
        "params": p.params(),
        "normalizer": { "mean": n.mean, "var": n.var, "count": n.count },
        "reward_scaler": scaler,
        "adam_steps": ck.adam.t,
        "envs": envs,
        "recent_episodes": episodes,
    })
}

fn current() -> Value {
    let (h, hp) = hierarchical();
    let (j, jp) = joint();
    json!({ "hierarchical": record(h, hp, 3), "joint": record(j, jp, 2) })
}

/// The first difference between `a` (now) and `b` (the reference), numbers compared by their bits.
fn first_difference(path: &str, a: &Value, b: &Value) -> Option<String> {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let same = x.as_u64() == y.as_u64()
                && x.as_i64() == y.as_i64()
                && x.as_f64().map(f64::to_bits) == y.as_f64().map(f64::to_bits);
            (!same).then(|| format!("{path}: {x} now, {y} in the reference"))
        }
        (Value::Array(x), Value::Array(y)) => {
            if x.len() != y.len() {
                return Some(format!(
                    "{path}: {} values now, {} in the reference",
                    x.len(),
                    y.len()
                ));
            }
            x.iter()
                .zip(y)
                .enumerate()
                .find_map(|(i, (u, v))| first_difference(&format!("{path}[{i}]"), u, v))
        }
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => first_difference(&format!("{path}.{k}"), u, v),
                (u, v) => Some(format!(
                    "{path}.{k}: {} now, {} in the reference",
                    u.map_or("absent".into(), Value::to_string),
                    v.map_or("absent".into(), Value::to_string)
                )),
            })
        }
        (x, y) => (x != y).then(|| format!("{path}: {x} now, {y} in the reference")),
    }
}

#[test]
fn training_is_bit_identical_to_the_reference() {
    let now = current();
    let path = reference_path();
    if std::env::var_os("RAT_WRITE_REFERENCE").is_some() {
        let text = serde_json::to_string_pretty(&now).unwrap() + "\n";
        std::fs::write(&path, text).unwrap();
        eprintln!("wrote {}", path.display());
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (RAT_WRITE_REFERENCE=1 writes it)", path.display()));
    let reference: Value = serde_json::from_str(&text).unwrap();
    if let Some(d) = first_difference("", &now, &reference) {
        panic!("training differs from the reference: {d}");
    }
    // The runs cover what the reference is meant to cover.
    let episodes = reference["hierarchical"]["recent_episodes"]
        .as_array()
        .unwrap();
    let falls = episodes.iter().filter(|e| e["terminated"] == true).count();
    assert!(
        falls > 0 && falls < episodes.len(),
        "{falls} falls in {} episodes",
        episodes.len()
    );
    assert!(reference["hierarchical"]["reward_scaler"].is_object());
    assert!(reference["joint"]["reward_scaler"].is_null());
}
