//! The trainer end to end on the treadmill test backend: real learning, determinism, checkpoints,
//! resume, and the typed errors of bad setups, bad files and failing backends.

use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::engine::{EngineId, FromFn};
use rat_core::env::Env;
use rat_core::error::{BackendError, EnvError};
use rat_core::leg::NUM_JOINTS;
use rat_core::rollout::rollout;
use rat_core::scene::CompiledScene;
use rat_core::spec::{ActionSpace, EnvSpec, Scene};
use rat_policies::checkpoint::{Checkpoint, PolicyFile};
use rat_policies::error::{CheckpointError, TrainError};
use rat_policies::testing::{Treadmill, TreadmillParams};
use rat_policies::{GaussianMlp, PpoConfig, TrainSetup, Trainer};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// A closure that makes backends, as the trainer's engine.
fn fx<F>(build: F) -> Arc<FromFn<F>> {
    Arc::new(FromFn::new(EngineId::Custom("treadmill"), build))
}

fn small_config(n_steps: usize) -> PpoConfig {
    let mut c = PpoConfig::sb3();
    c.n_steps = n_steps;
    c.batch_size = 64;
    c.n_epochs = 3;
    c
}

/// Shorter episodes and settling than the paper's, to keep the tests fast.
fn short_spec(space: ActionSpace, max_rl_steps: u32) -> EnvSpec {
    let mut s = EnvSpec::shipped();
    s.action_space = space;
    s.episode.max_rl_steps = max_rl_steps;
    s.episode.settle_steps = 50;
    s
}

fn setup(seed: u64, envs: usize, config: PpoConfig, spec: EnvSpec) -> TrainSetup {
    TrainSetup {
        scene: Scene::shipped("flat").unwrap(),
        env_spec: spec,
        config,
        seed,
        num_envs: envs,
    }
}

/// The checkpoint without its wall-clock fields, which are the only ones allowed to differ.
fn timeless(c: Checkpoint) -> Checkpoint {
    c.without_wall_clock()
}

fn train(s: TrainSetup, updates: usize) -> Trainer<Treadmill> {
    let mut t = Trainer::new(s, fx(Treadmill::build)).unwrap();
    for _ in 0..updates {
        t.iterate().unwrap();
    }
    t
}

fn deterministic_return(policy: &GaussianMlp, spec: &EnvSpec) -> f64 {
    let mut p = policy.clone();
    p.set_deterministic(true);
    let scene = CompiledScene::new(Scene::shipped("flat").unwrap(), spec.clone()).unwrap();
    let mut env = Env::new(Treadmill::new(TreadmillParams::default()), &scene);
    rollout(&mut env, &mut p, 0, None).unwrap().episode_return
}

#[test]
fn ppo_learns_to_walk_faster_on_the_treadmill() {
    // Full-length episodes (200 RL steps of 47 physics steps); 2 environments, 512 steps each per
    // update; otherwise SB3's defaults with a larger learning rate to fit a test's budget.
    let mut c = small_config(512);
    c.n_epochs = 10;
    c.learning_rate = 1e-3;
    let mut spec = EnvSpec::shipped();
    spec.episode.settle_steps = 50;
    let mut t = Trainer::new(setup(3, 2, c, spec.clone()), fx(Treadmill::build)).unwrap();
    let initial_deterministic = deterministic_return(t.policy(), &spec);
    let mut first = None;
    while t.counters().rl_steps < 30_720 {
        let row = t.iterate().unwrap();
        if first.is_none() {
            first = row.mean_return;
        }
    }
    let first = first.expect("episodes finish in the first update");
    let last = t.history().last().unwrap().mean_return.unwrap();
    let learned = deterministic_return(t.policy(), &spec);
    eprintln!(
        "training return {first:.2} -> {last:.2}; deterministic {initial_deterministic:.2} -> {learned:.2}; std {:.3}",
        t.policy().mean_std()
    );
    // The initial policy explores with sigma = 1 (a third of its actions clipped): about 22.
    // The best constant action scores 71 (see rat_policies::testing).
    assert!(first < 35.0, "initial training return {first}");
    assert!(
        last > 55.0 && last > first + 25.0,
        "training return {first} -> {last}"
    );
    assert!(
        learned > initial_deterministic + 5.0 && learned > 62.0,
        "deterministic return {initial_deterministic} -> {learned}"
    );
    assert!(
        t.policy().mean_std() < 0.95,
        "exploration narrows: {}",
        t.policy().mean_std()
    );
    let row = t.history().last().unwrap();
    assert!(row.approx_kl.is_finite() && row.clip_fraction > 0.0 && row.value_loss.is_finite());
}

#[test]
fn same_seed_and_envs_give_bit_identical_training() {
    let s = setup(
        7,
        2,
        small_config(128),
        short_spec(ActionSpace::Hierarchical, 50),
    );
    let a = timeless(train(s.clone(), 3).checkpoint());
    let b = timeless(train(s.clone(), 3).checkpoint());
    assert_eq!(a, b);
    let bits = |c: &Checkpoint| {
        c.policy
            .params
            .iter()
            .map(|p| p.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    let other_seed = timeless(
        train(
            TrainSetup {
                seed: 8,
                ..s.clone()
            },
            3,
        )
        .checkpoint(),
    );
    assert_ne!(bits(&a), bits(&other_seed));
    let other_k = timeless(train(TrainSetup { num_envs: 1, ..s }, 3).checkpoint());
    assert_ne!(bits(&a), bits(&other_k));
}

#[test]
fn a_resumed_run_is_bit_identical_to_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("checkpoint.json");
    // Episodes of 50 steps, buffers of 96 per env: checkpoints fall in the middle of episodes.
    let s = setup(
        11,
        2,
        small_config(96),
        short_spec(ActionSpace::Hierarchical, 50),
    );
    let uninterrupted = timeless(train(s.clone(), 5).checkpoint());
    {
        let t = train(s.clone(), 2);
        t.checkpoint().save(&path).unwrap();
        // The trainer is dropped here, as if the process were killed after the checkpoint.
    }
    let loaded = Checkpoint::load(&path).unwrap();
    assert!(
        loaded.envs.iter().any(|e| e.episode_length > 0),
        "an episode is in progress"
    );
    let mut resumed = Trainer::resume(loaded, s, fx(Treadmill::build)).unwrap();
    for _ in 0..3 {
        resumed.iterate().unwrap();
    }
    assert_eq!(timeless(resumed.checkpoint()), uninterrupted);
}

#[test]
fn joint_space_training_runs_with_8_actions() {
    let s = setup(2, 1, small_config(256), short_spec(ActionSpace::Joint, 4));
    let t = train(s, 2);
    assert_eq!(t.policy().action_dim(), 8);
    assert_eq!(t.policy().observation_dim(), 16);
    let c = t.checkpoint();
    // One physics step per RL step: episodes of 4 * 47 steps, 50 settling steps per reset.
    assert_eq!(t.counters().rl_steps, 512);
    assert!(
        c.recent_episodes
            .iter()
            .all(|e| e.length == 4 * 47 && !e.terminated)
    );
    let episodes = t.counters().episodes;
    assert_eq!(t.counters().physics_steps, 512 + 50 * (episodes + 1));
}

#[test]
fn time_limits_are_truncations_with_a_bootstrap_value() {
    let s = setup(
        5,
        1,
        small_config(120),
        short_spec(ActionSpace::Hierarchical, 50),
    );
    let t = train(s, 1);
    let c = t.checkpoint();
    // 120 steps of episodes of 50: two finished, at the time limit, not terminal.
    assert_eq!(c.recent_episodes.len(), 2);
    assert!(
        c.recent_episodes
            .iter()
            .all(|e| e.length == 50 && !e.terminated)
    );
    assert_eq!(c.envs[0].episode_length, 20);
    assert_eq!(c.envs[0].episode, 2);
}

fn field<B: PhysicsBackend + 'static>(r: Result<Trainer<B>, TrainError>) -> String {
    match r {
        Err(TrainError::Checkpoint(CheckpointError::Mismatch { field, .. })) => field,
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("a mismatched resume was accepted"),
    }
}

#[test]
fn mismatched_resumes_are_typed_errors() {
    let s = setup(
        1,
        2,
        small_config(64),
        short_spec(ActionSpace::Hierarchical, 30),
    );
    let ck = train(s.clone(), 1).checkpoint();
    assert_eq!(
        field(Trainer::resume(
            ck.clone(),
            TrainSetup {
                seed: 2,
                ..s.clone()
            },
            fx(Treadmill::build)
        )),
        "seed"
    );
    assert_eq!(
        field(Trainer::resume(
            ck.clone(),
            TrainSetup {
                num_envs: 1,
                ..s.clone()
            },
            fx(Treadmill::build)
        )),
        "num_envs"
    );
    let mut c = s.config.clone();
    c.network.policy_hidden = vec![32, 32];
    assert_eq!(
        field(Trainer::resume(
            ck.clone(),
            TrainSetup {
                config: c,
                ..s.clone()
            },
            fx(Treadmill::build)
        )),
        "config.network.policy_hidden"
    );
    let mut c = s.config.clone();
    c.n_epochs = 4;
    assert_eq!(
        field(Trainer::resume(
            ck.clone(),
            TrainSetup {
                config: c,
                ..s.clone()
            },
            fx(Treadmill::build)
        )),
        "config.n_epochs"
    );
    assert_eq!(
        field(Trainer::resume(
            ck.clone(),
            TrainSetup {
                env_spec: short_spec(ActionSpace::Joint, 30),
                ..s.clone()
            },
            fx(Treadmill::build)
        )),
        "action_space"
    );
    assert_eq!(
        field(Trainer::resume(
            ck.clone(),
            TrainSetup {
                env_spec: short_spec(ActionSpace::Hierarchical, 31),
                ..s.clone()
            },
            fx(Treadmill::build)
        )),
        "env_spec.episode.max_rl_steps"
    );
    assert_eq!(
        field(Trainer::resume(
            ck.clone(),
            TrainSetup {
                scene: Scene::shipped("planks").unwrap(),
                ..s.clone()
            },
            fx(Treadmill::build)
        )),
        "terrain"
    );
    assert_eq!(
        field(Trainer::resume(
            ck,
            s,
            fx(|_: &CompiledScene| Ok(Renamed(Treadmill::new(TreadmillParams::default()))))
        )),
        "backend"
    );
}

#[test]
fn damaged_checkpoint_files_are_typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.json");
    let s = setup(
        1,
        1,
        small_config(64),
        short_spec(ActionSpace::Hierarchical, 30),
    );
    let t = train(s, 1);
    t.checkpoint().save(&path).unwrap();
    let good = std::fs::read(&path).unwrap();
    let damaged = dir.path().join("d.json");
    std::fs::write(&damaged, &good[..good.len() * 2 / 3]).unwrap();
    assert!(matches!(
        Checkpoint::load(&damaged),
        Err(CheckpointError::Truncated { .. })
    ));
    let mut flipped = good.clone();
    let at = good.len() / 2;
    flipped[at] = if flipped[at] == b'1' { b'2' } else { b'1' };
    std::fs::write(&damaged, &flipped).unwrap();
    assert!(matches!(
        Checkpoint::load(&damaged),
        Err(CheckpointError::ChecksumMismatch { .. })
    ));
    assert!(matches!(
        Checkpoint::load(dir.path().join("missing.json")),
        Err(CheckpointError::Io { .. })
    ));
    // A policy file is not a checkpoint, and vice versa.
    let policy = dir.path().join("policy.json");
    t.policy_file().save(&policy).unwrap();
    assert!(matches!(
        Checkpoint::load(&policy),
        Err(CheckpointError::WrongFormat { .. })
    ));
    assert!(matches!(
        PolicyFile::load(&path),
        Err(CheckpointError::WrongFormat { .. })
    ));
    // The policy file alone reproduces the trained policy's deterministic actions.
    let file = PolicyFile::load(&policy).unwrap();
    assert_eq!(file.policy.params, t.policy().params());
    assert!(file.to_policy().is_deterministic());
    assert_eq!(file.trained.backend, "treadmill");
}

#[test]
fn a_tampered_episode_fails_to_replay() {
    let s = setup(
        4,
        1,
        small_config(70),
        short_spec(ActionSpace::Hierarchical, 50),
    );
    let mut ck = train(s.clone(), 1).checkpoint();
    ck.envs[0].observation[6] += 1e-12;
    match Trainer::resume(ck, s, fx(Treadmill::build)) {
        Err(TrainError::ReplayMismatch {
            env: 0, steps: 20, ..
        }) => {}
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("a tampered checkpoint resumed"),
    }
}

#[test]
fn failing_backends_are_typed_errors() {
    let s = setup(
        1,
        2,
        small_config(64),
        short_spec(ActionSpace::Hierarchical, 30),
    );
    let r = Trainer::new(
        s.clone(),
        fx(|_: &CompiledScene| -> Result<Treadmill, BackendError> {
            Err(BackendError::MissingDependency {
                backend: "x".into(),
                what: "libx".into(),
                install: "apt-get install libx".into(),
            })
        }),
    );
    assert!(matches!(
        r,
        Err(TrainError::Backend {
            source: BackendError::MissingDependency { .. },
            ..
        })
    ));
    // Environment 1's engine fails after 1000 physics steps.
    let built = Arc::new(AtomicU64::new(0));
    let b2 = built.clone();
    let mut t = Trainer::new(
        s.clone(),
        fx(move |_: &CompiledScene| {
            let k = b2.fetch_add(1, Ordering::SeqCst);
            Ok(Failing {
                inner: Treadmill::new(TreadmillParams::default()),
                fail_after: if k == 1 { 1000 } else { u64::MAX },
                steps: 0,
                panic: false,
            })
        }),
    )
    .unwrap();
    match t.iterate() {
        Err(TrainError::Env {
            source: EnvError::Backend(BackendError::Engine { .. }),
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    // A worker that panics is reported, not propagated.
    let mut t = Trainer::new(
        s,
        fx(|_: &CompiledScene| {
            Ok(Failing {
                inner: Treadmill::new(TreadmillParams::default()),
                fail_after: 500,
                steps: 0,
                panic: true,
            })
        }),
    )
    .unwrap();
    match t.iterate() {
        Err(TrainError::WorkerDied { env: 0, message }) => {
            assert!(message.contains("engine exploded"), "{message}")
        }
        other => panic!("{other:?}"),
    }
}

/// The treadmill under another name.
struct Renamed(Treadmill);

impl PhysicsBackend for Renamed {
    type Snapshot = <Treadmill as PhysicsBackend>::Snapshot;
    fn name(&self) -> &'static str {
        "renamed"
    }
    fn reset(&mut self, i: &InitialState) -> Result<(), BackendError> {
        self.0.reset(i)
    }
    fn set_joint_targets(&mut self, t: &[f64; NUM_JOINTS]) {
        self.0.set_joint_targets(t)
    }
    fn step(&mut self) -> Result<(), BackendError> {
        self.0.step()
    }
    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        self.0.sensors()
    }
    fn snapshot(&mut self) -> Result<Self::Snapshot, BackendError> {
        self.0.snapshot()
    }
    fn restore(&mut self, s: &Self::Snapshot) -> Result<(), BackendError> {
        self.0.restore(s)
    }
}

/// A treadmill whose engine fails (or panics) after a number of physics steps.
struct Failing {
    inner: Treadmill,
    fail_after: u64,
    steps: u64,
    panic: bool,
}

impl PhysicsBackend for Failing {
    type Snapshot = <Treadmill as PhysicsBackend>::Snapshot;
    fn name(&self) -> &'static str {
        "treadmill"
    }
    fn reset(&mut self, i: &InitialState) -> Result<(), BackendError> {
        self.inner.reset(i)
    }
    fn set_joint_targets(&mut self, t: &[f64; NUM_JOINTS]) {
        self.inner.set_joint_targets(t)
    }
    fn step(&mut self) -> Result<(), BackendError> {
        self.steps += 1;
        if self.steps > self.fail_after {
            if self.panic {
                panic!("engine exploded");
            }
            return Err(BackendError::Engine {
                backend: "treadmill".into(),
                message: "worker process died".into(),
            });
        }
        self.inner.step()
    }
    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        self.inner.sensors()
    }
    fn snapshot(&mut self) -> Result<Self::Snapshot, BackendError> {
        self.inner.snapshot()
    }
    fn restore(&mut self, s: &Self::Snapshot) -> Result<(), BackendError> {
        self.inner.restore(s)
    }
}

#[test]
fn reward_scaling_changes_the_buffer_not_the_reported_returns_and_resumes_bit_identically() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("checkpoint.json");
    let spec = short_spec(ActionSpace::Hierarchical, 50);
    let mut scaled = small_config(96);
    scaled.reward_norm.enabled = true;
    let plain = setup(13, 2, small_config(96), spec.clone());
    let s = setup(13, 2, scaled, spec);
    let a = train(plain, 2);
    let b = train(s.clone(), 2);
    // The first collection is the same (same policy and seeds): the same episodes are reported in
    // the env's units, while the update learned from scaled rewards.
    assert_eq!(a.history()[0].mean_return, b.history()[0].mean_return);
    assert_ne!(a.history()[0].value_loss, b.history()[0].value_loss);
    let ck = b.checkpoint();
    let scaler = ck
        .reward_scaler
        .as_ref()
        .expect("saved with the checkpoint");
    assert_eq!(scaler.returns.len(), 2);
    assert!(scaler.count > 190.0 && scaler.var > 0.0);
    assert!(a.checkpoint().reward_scaler.is_none());
    // Stopped and resumed: bit-identical to an uninterrupted run, scaler state included.
    let uninterrupted = timeless(train(s.clone(), 4).checkpoint());
    ck.save(&path).unwrap();
    let mut resumed = Trainer::resume(
        Checkpoint::load(&path).unwrap(),
        s.clone(),
        fx(Treadmill::build),
    )
    .unwrap();
    for _ in 0..2 {
        resumed.iterate().unwrap();
    }
    assert_eq!(timeless(resumed.checkpoint()), uninterrupted);
    // A checkpoint whose scaler contradicts its config is a typed error.
    let mut bad = Checkpoint::load(&path).unwrap();
    bad.reward_scaler = None;
    bad.save(&path).unwrap();
    assert!(matches!(
        Checkpoint::load(&path),
        Err(CheckpointError::Inconsistent { field, .. }) if field == "reward_scaler"
    ));
}
