//! Reference test of the env's public behaviour (issue 10, "the env in parts").
//!
//! The env runs over a small analytic backend whose sensors depend on the joint targets it receives
//! (so a change of the action mapping shows), in both action spaces, with start noise, IMU noise and
//! IMU latency switched on and tracing on. Every number the env returns (observations, rewards,
//! info fields, reset infos, trace samples, errors) and every joint target it sends is hashed bit
//! for bit. The digests below were recorded from the env before it was split into parts; a
//! refactor must leave them unchanged.

use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::env::{Env, ResetInfo, StepResult, Termination, TraceSample};
use rat_core::error::{BackendError, DivergenceReason, EnvError};
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::{UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use rat_core::spec::{
    ActionSpace, CurvesSpec, EnvSpec, ImuNoiseSpec, InitNoiseSpec, Scene, VelocityFrame,
};

/// FNV-1a (64 bit) over the bit patterns of everything fed in.
#[derive(Debug, Clone, Copy)]
struct Digest(u64);

impl Digest {
    fn new() -> Digest {
        Digest(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn bool(&mut self, v: bool) {
        self.u64(u64::from(v));
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.bytes(s.as_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.f64(x);
        }
    }
    fn vec3(&mut self, v: &Vector3<f64>) {
        self.f64s(v.as_slice());
    }
    fn quat(&mut self, q: &UnitQuaternion<f64>) {
        self.f64s(q.coords.as_slice());
    }
    fn frame(&mut self, f: &SensorFrame) {
        self.f64(f.sim_time_s);
        self.vec3(&f.imu_velocity_body);
        self.vec3(&f.imu_gyro_body);
        self.quat(&f.orientation);
        self.vec3(&f.imu_position_world);
        self.f64s(&f.joint_positions);
        self.f64s(&f.joint_velocities);
        self.f64s(&f.joint_torques);
        match f.foot_contacts {
            None => self.u64(2),
            Some(c) => c.iter().for_each(|&b| self.bool(b)),
        }
    }
    fn initial(&mut self, s: &InitialState) {
        self.vec3(&s.body_position_m);
        self.quat(&s.body_orientation);
        self.f64s(&s.joint_angles);
        self.f64s(&s.joint_targets);
    }
    fn reset(&mut self, obs: &[f64], info: &ResetInfo) {
        self.str("reset");
        self.f64s(obs);
        self.u64(info.seed);
        self.initial(&info.initial_state);
        self.f64(info.sim_time_s);
        self.u64(info.physics_steps);
        self.vec3(&info.start_position_m);
    }
    fn step(&mut self, out: &StepResult) {
        self.str("step");
        self.f64s(&out.observation);
        self.f64(out.reward);
        self.bool(out.terminated);
        self.bool(out.truncated);
        let i = &out.info;
        for (name, v) in i.reward_terms.named() {
            self.str(name);
            self.f64(v);
        }
        self.f64(i.reward_terms.total());
        self.u64(i.rl_step);
        self.f64(i.sim_time_s);
        self.u64(i.physics_steps);
        self.f64(i.forward_distance_m);
        self.vec3(&i.body_position_m);
        self.f64(i.height_above_terrain_m);
        self.bool(i.passed);
        match &i.termination {
            None => self.str("none"),
            Some(Termination::Fell { height_m }) => {
                self.str("fell");
                self.f64(*height_m);
            }
            Some(Termination::Diverged { sim_time_s, reason }) => {
                self.str("diverged");
                self.f64(*sim_time_s);
                self.str(&reason.to_string());
            }
        }
        self.u64(u64::from(i.clipped_motor_signals));
        self.f64(i.mechanical_energy_j);
        self.frame(&i.sensors);
    }
    fn trace(&mut self, t: &[TraceSample]) {
        self.str("trace");
        self.u64(t.len() as u64);
        for s in t {
            self.f64(s.sim_time_s);
            self.u64(s.rl_step);
            self.vec3(&s.body_position_m);
            self.quat(&s.orientation);
            self.f64s(&s.joint_positions);
            self.f64s(&s.joint_targets);
            match s.foot_contacts {
                None => self.u64(2),
                Some(c) => c.iter().for_each(|&b| self.bool(b)),
            }
            self.f64s(&s.action);
        }
    }
    fn error(&mut self, e: &EnvError) {
        self.str("error");
        self.str(&e.to_string());
    }
}

/// How the analytic backend fails, if it does.
#[derive(Debug, Clone, Copy)]
enum Failure {
    None,
    /// `step` reports a divergence on this physics step (1-based since reset).
    DivergeAt(u64),
    /// The sensors read NaN from this physics step on.
    NanFrom(u64),
    /// The trunk drops to 3 cm from this physics step on.
    FallFrom(u64),
}

/// A deterministic analytic "robot": first-order servos following the targets, a trunk whose
/// velocity, gyro, attitude and height are smooth functions of the joint angles.
struct Analytic {
    dt: f64,
    k: u64,
    q: [f64; NUM_JOINTS],
    qd: [f64; NUM_JOINTS],
    tau: [f64; NUM_JOINTS],
    target: [f64; NUM_JOINTS],
    pos: Vector3<f64>,
    yaw: f64,
    contacts: bool,
    failure: Failure,
    /// Digest of every `reset` state and joint target received.
    received: Digest,
    targets_sent: u64,
}

impl Analytic {
    fn new(dt: f64, contacts: bool, failure: Failure) -> Analytic {
        Analytic {
            dt,
            k: 0,
            q: [0.0; NUM_JOINTS],
            qd: [0.0; NUM_JOINTS],
            tau: [0.0; NUM_JOINTS],
            target: [0.0; NUM_JOINTS],
            pos: Vector3::zeros(),
            yaw: 0.0,
            contacts,
            failure,
            received: Digest::new(),
            targets_sent: 0,
        }
    }

    fn body_velocity(&self) -> Vector3<f64> {
        let q = &self.q;
        Vector3::new(
            0.09 + 0.3 * (q[0] - q[2] + q[6] - q[4]).sin() + 0.02 * self.qd[1],
            0.01 * (q[1] + q[3]).cos() - 0.005 * self.qd[5],
            0.004 * (q[7] - q[5]) + 0.001 * self.qd[0],
        )
    }

    fn gyro(&self) -> Vector3<f64> {
        let q = &self.q;
        Vector3::new(
            0.3 * (q[1] - q[3]),
            0.2 * self.qd[0] - 0.1 * self.qd[6],
            0.1 * (7.0 * self.k as f64 * self.dt).sin() + 0.05 * (q[2] - q[4]),
        )
    }

    fn orientation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(0.05 * self.q[0].sin(), 0.03 * self.q[5], self.yaw)
    }
}

impl PhysicsBackend for Analytic {
    type Snapshot = u64;
    fn name(&self) -> &'static str {
        "analytic"
    }
    fn reset(&mut self, s: &InitialState) -> Result<(), BackendError> {
        self.received.initial(s);
        self.k = 0;
        self.q = s.joint_angles;
        self.qd = [0.0; NUM_JOINTS];
        self.tau = [0.0; NUM_JOINTS];
        self.target = s.joint_targets;
        self.pos = s.body_position_m;
        self.yaw = s.body_orientation.euler_angles().2;
        Ok(())
    }
    fn set_joint_targets(&mut self, t: &[f64; NUM_JOINTS]) {
        self.received.f64s(t);
        self.targets_sent += 1;
        self.target = *t;
    }
    fn step(&mut self) -> Result<(), BackendError> {
        self.k += 1;
        if let Failure::DivergeAt(k) = self.failure
            && self.k == k
        {
            return Err(BackendError::Diverged {
                backend: "analytic".into(),
                sim_time_s: self.k as f64 * self.dt,
                reason: DivergenceReason::EngineWarning {
                    message: "analytic blow-up".into(),
                },
            });
        }
        for j in 0..NUM_JOINTS {
            self.tau[j] = 0.4 * (self.target[j] - self.q[j]) - 0.01 * self.qd[j];
            self.qd[j] += self.tau[j] * self.dt * 400.0;
            self.q[j] += self.qd[j] * self.dt;
        }
        let v = self.orientation() * self.body_velocity();
        self.pos += v * self.dt;
        self.yaw += self.gyro().z * self.dt;
        Ok(())
    }
    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        let t = self.k as f64 * self.dt;
        let mut f = SensorFrame {
            sim_time_s: t,
            imu_velocity_body: self.body_velocity(),
            imu_gyro_body: self.gyro(),
            orientation: self.orientation(),
            imu_position_world: Vector3::new(
                self.pos.x,
                self.pos.y,
                0.064 + 0.004 * (3.0 * t).sin() + 0.002 * self.q[1].sin(),
            ),
            joint_positions: self.q,
            joint_velocities: self.qd,
            joint_torques: self.tau,
            foot_contacts: self
                .contacts
                .then(|| [0, 1, 2, 3].map(|l| self.q[2 * l + 1] < self.target[2 * l + 1])),
        };
        match self.failure {
            Failure::NanFrom(k) if self.k >= k => f.joint_velocities[3] = f64::NAN,
            Failure::FallFrom(k) if self.k >= k => f.imu_position_world.z = 0.03,
            _ => {}
        }
        Ok(f)
    }
    fn snapshot(&mut self) -> Result<u64, BackendError> {
        Ok(self.k)
    }
    fn restore(&mut self, _: &u64) -> Result<(), BackendError> {
        Ok(())
    }
}

/// The shipped robot on planks with a closer finish line, noisy starts and a noisy, late IMU.
fn scene(space: ActionSpace, imu: ImuNoiseSpec) -> CompiledScene {
    let mut s = Scene::shipped("planks").unwrap();
    s.terrain.finish_line_x_m = 0.6;
    let mut env = EnvSpec::shipped();
    env.action_space = space;
    env.episode.init_noise = InitNoiseSpec::evaluation();
    env.episode.imu = imu;
    CompiledScene::new(s, env).unwrap()
}

const IMU: ImuNoiseSpec = ImuNoiseSpec {
    velocity_std_mps: 0.05,
    gyro_std_radps: 0.1,
    latency_steps: 7,
};

fn ratios(k: u64) -> [f64; 4] {
    [0, 1, 2, 3].map(|i| 0.5 + 0.5 * (0.37 * k as f64 + f64::from(i)).sin())
}

fn signals(k: u64) -> [f64; 8] {
    [0, 1, 2, 3, 4, 5, 6, 7]
        .map(|i| (1.3 * (0.11 * k as f64 + 0.7 * f64::from(i)).sin()).clamp(-1.0, 1.0))
}

/// Runs `steps` RL steps (or until the episode ends) and hashes everything; returns the last result
/// and the motor signals clipped over the episode.
fn run(
    env: &mut Env<Analytic>,
    d: &mut Digest,
    seed: u64,
    steps: u64,
    action: impl Fn(u64) -> Vec<f64>,
) -> (Option<StepResult>, u64) {
    let (obs, info) = env.reset(seed).unwrap();
    d.reset(&obs, &info);
    let mut last = None;
    let mut clipped = 0;
    for k in 0..steps {
        let out = env.step(&action(k)).unwrap();
        d.step(&out);
        clipped += u64::from(out.info.clipped_motor_signals);
        let done = out.terminated || out.truncated;
        last = Some(out);
        if done {
            break;
        }
    }
    d.trace(env.trace().unwrap());
    (last, clipped)
}

fn finish(env: &Env<Analytic>, d: &mut Digest) -> u64 {
    d.u64(env.backend().received.0);
    d.u64(env.backend().targets_sent);
    d.u64(u64::from(env.physics_steps_per_step()));
    d.u64(env.max_steps());
    d.0
}

fn check(name: &str, got: u64, want: u64) {
    assert_eq!(
        got, want,
        "{name}: digest {got:#018x}, recorded {want:#018x}"
    );
}

#[test]
fn hierarchical_space_with_noise_latency_and_tracing_is_unchanged() {
    let scene = scene(ActionSpace::Hierarchical, IMU);
    let mut env = Env::new(
        Analytic::new(scene.timestep_s(), true, Failure::None),
        &scene,
    );
    env.set_tracing(true);
    let mut d = Digest::new();
    // A whole episode to truncation, with rejected actions in between (they simulate nothing).
    let (obs, info) = env.reset(11).unwrap();
    d.reset(&obs, &info);
    let mut last = None;
    for k in 0..250 {
        if k % 37 == 5 {
            d.error(&env.step(&[0.5, 1.5, 0.0, 0.0]).unwrap_err());
            d.error(&env.step(&[0.5, f64::NAN, 0.0, 0.0]).unwrap_err());
            d.error(&env.step(&[0.5; 3]).unwrap_err());
        }
        if k == 120 {
            // Changed mid-episode: the later samples see the new latency and noise.
            env.set_imu_noise(ImuNoiseSpec {
                velocity_std_mps: 0.02,
                gyro_std_radps: 0.0,
                latency_steps: 30,
            })
            .unwrap();
        }
        match env.step(&ratios(k)) {
            Ok(out) => {
                d.step(&out);
                last = Some(out);
            }
            Err(e) => {
                d.error(&e);
                break;
            }
        }
    }
    let last = last.unwrap();
    assert!(last.truncated && !last.terminated);
    assert!(last.info.passed, "{:?}", last.info.body_position_m);
    assert_eq!(last.info.rl_step, 200);
    d.trace(env.trace().unwrap());
    assert_eq!(env.trace().unwrap().len(), 500 + 200 * 47);
    // A second episode on the same env (with the changed IMU) until a few steps in.
    let out = run(&mut env, &mut d, 12, 30, |k| ratios(k + 3).to_vec())
        .0
        .unwrap();
    let spot = [
        out.reward,
        out.observation[6],
        out.observation[11],
        out.info.forward_distance_m,
        out.info.mechanical_energy_j,
        last.info.forward_distance_m,
    ];
    d.f64s(&spot);
    assert_eq!(
        spot,
        [
            -0.3091694479075928,
            -0.17211959671793237,
            0.1501154816175068,
            0.22088585530552413,
            0.23151083196836666,
            0.9279359041012691
        ]
    );
    check("hierarchical", finish(&env, &mut d), 0xb7ef_09f5_c68c_652b);
}

#[test]
fn joint_space_with_noise_latency_tracing_and_a_fall_is_unchanged() {
    let imu = ImuNoiseSpec {
        latency_steps: 3,
        ..IMU
    };
    let scene = scene(ActionSpace::Joint, imu);
    let mut env = Env::new(
        Analytic::new(scene.timestep_s(), false, Failure::FallFrom(1400)),
        &scene,
    );
    env.set_tracing(true);
    let mut d = Digest::new();
    d.error(&env.step(&signals(0)).unwrap_err());
    let (out, clipped) = run(&mut env, &mut d, 5, 2000, |k| signals(k).to_vec());
    let out = out.unwrap();
    assert_eq!(clipped, 0, "signals in [-1, 1] map into the command range");
    assert!(matches!(
        out.info.termination,
        Some(Termination::Fell { .. })
    ));
    assert_eq!(out.info.rl_step, 900);
    d.error(&env.step(&signals(1)).unwrap_err());
    d.error(&env.step(&[0.0; 4]).unwrap_err());
    let spot = [
        out.reward,
        out.observation[8],
        out.observation[15],
        out.info.forward_distance_m,
        out.info.height_above_terrain_m,
    ];
    d.f64s(&spot);
    assert_eq!(
        spot,
        [
            -0.8902628762926689,
            3.0,
            -0.00896466504226967,
            0.1624586429283073,
            0.019999999999999997
        ]
    );
    check("joint", finish(&env, &mut d), 0xf529_23d0_2494_bde2);
}

#[test]
fn divergences_clipping_body_frame_and_no_settling_are_unchanged() {
    let mut d = Digest::new();
    // An engine divergence in the middle of the fourth cluster, then a NaN sensor reading.
    for (failure, steps) in [
        (Failure::DivergeAt(500 + 3 * 47 + 20), 10),
        (Failure::NanFrom(500 + 47 + 5), 10),
    ] {
        let scene = scene(ActionSpace::Hierarchical, IMU);
        let mut env = Env::new(Analytic::new(scene.timestep_s(), true, failure), &scene);
        env.set_tracing(true);
        let out = run(&mut env, &mut d, 3, steps, |k| ratios(k).to_vec())
            .0
            .unwrap();
        assert!(out.terminated, "{failure:?}");
        assert!(matches!(
            out.info.termination,
            Some(Termination::Diverged { .. })
        ));
        d.error(&env.step(&[0.5; 4]).unwrap_err());
        let f = finish(&env, &mut d);
        d.u64(f);
    }
    // The paper's text curves (clipped motor signals), body-frame velocity, no settling, the
    // longest latency, in both spaces.
    for space in [ActionSpace::Hierarchical, ActionSpace::Joint] {
        let base = scene(space, IMU);
        let mut spec = base.env().clone();
        spec.curves = CurvesSpec::paper_text();
        spec.reward.velocity_frame = VelocityFrame::Body;
        spec.reward.direction = [1.0, 0.2, 0.0];
        spec.episode.settle_steps = 0;
        spec.episode.imu.latency_steps = 64;
        let scene = base.with_env(spec).unwrap();
        let mut env = Env::new(
            Analytic::new(scene.timestep_s(), true, Failure::None),
            &scene,
        );
        env.set_tracing(true);
        let (out, clipped) = run(&mut env, &mut d, 9, 120, |k| match space {
            ActionSpace::Hierarchical => ratios(2 * k).to_vec(),
            ActionSpace::Joint => signals(3 * k).to_vec(),
        });
        let out = out.unwrap();
        assert_eq!(
            clipped > 0,
            space == ActionSpace::Hierarchical,
            "{space:?}: the paper's text curves are clipped"
        );
        d.f64s(&[out.reward, out.info.mechanical_energy_j]);
        // Tracing off: nothing is recorded.
        env.set_tracing(false);
        assert!(env.trace().is_none());
        let (obs, info) = env.reset(10).unwrap();
        d.reset(&obs, &info);
        d.step(&env.step(&vec![0.25; space.action_dim()]).unwrap());
        let f = finish(&env, &mut d);
        d.u64(f);
    }
    // The start state alone.
    let scene = scene(ActionSpace::Hierarchical, IMU);
    let env = Env::new(
        Analytic::new(scene.timestep_s(), true, Failure::None),
        &scene,
    );
    for seed in [0, 1, 2, u64::MAX] {
        d.initial(&env.initial_state(seed));
    }
    check("divergences", d.0, 0x7031_723e_357c_0b9e);
}
