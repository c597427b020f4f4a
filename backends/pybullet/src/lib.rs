//! PyBullet 3.2.7 backend of the rat-robot workspace: the same twin and terrains in Bullet,
//! embedded through pyo3.
//!
//! Two [`PhysicsBackend`](rat_core::PhysicsBackend)s:
//! - [`PyBulletBackend`]: one pybullet DIRECT client in this process's embedded CPython;
//! - [`PyBulletWorker`]: the same backend in a worker process of its own, behind pipes
//!   ([`worker`]). PyBullet never releases the GIL, so in-process backends step one at a time;
//!   threads that each own a worker step in parallel.
//!
//! ```no_run
//! use rat_core::env::Env;
//! use rat_core::scene::CompiledScene;
//! let scene = CompiledScene::shipped("planks").unwrap();
//! let backend = rat_pybullet::PyBulletBackend::new(&scene).unwrap(); // or PyBulletWorker::new
//! let mut env = Env::new(backend, &scene);
//! let (obs, _) = env.reset(0).unwrap();
//! let out = env.step(&[1.0; 4]).unwrap();
//! # let _ = (obs, out);
//! ```
//!
//! # Set-up
//! Nothing to set by hand: `scripts/setup-venv.sh` creates the project's `.venv` (CPython 3.11,
//! `pybullet==3.2.7`, numpy), the workspace's `.cargo/config.toml` links Debian's libpython, and
//! [`python::ensure`] starts the venv's interpreter on first use. Without the venv or its packages
//! every constructor returns [`BackendError::MissingDependency`](rat_core::BackendError) naming
//! the script; another pybullet version is a
//! [`VersionMismatch`](rat_core::BackendError::VersionMismatch).
//!
//! # How the twin is built
//! - **Client.** One DIRECT client per backend; every pybullet call passes its client id
//!   (positionally, with cached callables, on the hot path).
//! - **Robot.** [`RobotModel`](rat_core::model::RobotModel) compiled into URDF ([`urdf`]) with
//!   explicit inertials in their principal frames, loaded with `URDF_USE_INERTIA_FROM_FILE` from
//!   an in-memory file; checked in at `models/generated/pybullet/rat.urdf` (drift-tested). Self
//!   collision off, base damping off, joint damping in the servo law, no joint speed cap.
//! - **Terrain.** A `GEOM_PLANE` at `z = 0` and one static body per obstacle
//!   (`createCollisionShape` + `createMultiBody`: boxes with their half-extents, cylinders with
//!   `height = 2 half_length` along local `z`, orientation `R = Rz Ry Rx` from the spec's rpy).
//! - **Friction.** Bullet multiplies per-link coefficients; [`friction::plan`] picks per-object
//!   values whose products equal the spec's max rule for every pair (ground 1.0, body 1.0, foot
//!   1.4: foot on ground = 1.4), torsional and rolling friction included, and rejects terrains
//!   where no such values exist.
//! - **Servos.** [`ServoMode::Emulated`] by default; see below.
//! - **Solver.** [`ConstraintSolver::Dantzig`] with 200 iterations (used when the pivoting solver
//!   falls back to PGS). Bullet's default sequential-impulse (PGS) solver does not converge with
//!   1-3 g links against the 0.32 kg trunk: in stance the joints missed their motor targets by
//!   0.12 rad RMS at 50 iterations (0.01 rad at 200), and its fixed sweep order biased the trot's
//!   heading (0.9 m sideways over 1.0 m forward on flat). Dantzig solves each step's contact and
//!   motor LCP exactly and is also faster here (2.0 s against 3.6-4.7 s per 200-step rollout).
//! - **Sensors.** pybullet's base frame is the trunk's *inertial* frame; poses are converted to the
//!   trunk frame (origin at the IMU). IMU velocity = `v_com + w x (p_imu - p_com)` and the gyro,
//!   both rotated into the body frame; foot contacts from one `getContactPoints` per step (a foot
//!   touches when a point on its link is within 0.1 mm or carries normal force); joint torques are
//!   Bullet's applied motor torque plus `armature x joint acceleration` (the actuator force MuJoCo
//!   reports), or the law's torque in [`ServoMode::ExplicitTorque`].
//! - **Reset, snapshots.** `reset` restores the state saved right after building and re-adds the
//!   robot's colliders, which drops contact manifolds a previous episode left behind (without
//!   that, a robot reset to where it stood warm-starts from old impulses and the episode differs
//!   in the last bits). Snapshots are `saveState` plus the Rust-side state; the pybullet state is
//!   removed when the last clone is dropped (each costs ~128 KB). Motor commands are resent every
//!   step, since `saveState` does not hold them.
//! - **Divergence.** Non-finite sensors, body speed over 50 m/s or joint speed over 500 rad/s end
//!   the episode as [`BackendError::Diverged`](rat_core::BackendError::Diverged).
//! - **GIL.** [`python::ensure`] starts Python once per process; every call attaches with
//!   `Python::attach`; no Rust lock is ever held across a pyo3 call (see [`stdio`]), which keeps
//!   `cargo test`'s parallel threads correct.
//! - **Stdout.** pybullet's C-level prints go to stderr: import, connect, loading, building and
//!   `restoreState` run with fd 1 pointed at stderr ([`stdio::with_c_stdout_on_stderr`]), and a
//!   worker's stdout is its protocol pipe with its fd 1 on stderr.
//!
//! # Servo mode, measured
//! `examples/servo-compare.rs` runs the same robot, initial state and targets in MuJoCo 3.17 (the
//! MuJoCo backend's MJCF through the venv's `mujoco`) and in each mode (Dantzig solver, shipped
//! spec). RMS joint-angle difference to MuJoCo (rad):
//!
//! | scenario | emulated | implicit_pd | explicit_torque |
//! |---|---:|---:|---:|
//! | 0.3 rad steps in free fall (conformance `servo_step`), 0.15 s | **0.0023** | 0.0411 | 0.0286 |
//! | trot targets in free fall, 1.4 s | **0.0028** | 0.0536 | 0.0332 |
//! | trot on flat ground, 18.8 s | 0.0200 | 0.0259 | 0.0148 |
//! | forward distance on flat (MuJoCo 2.132 m) | **1.943 m** | 0.192 m | -0.234 m |
//!
//! The LF knee's 0.3 rad step rises (10-90 %) in 16 ms with 42 % overshoot in MuJoCo and in
//! `emulated`, in 2 ms with 2 % in `implicit_pd` (no saturation through the armature: the motor only
//! sees the 1e-6 kg m^2 link) and in 16 ms with 8 % in `explicit_torque` (the armature as link
//! inertia also couples to the trunk). `emulated` reproduces MuJoCo's saturated, armature-loaded
//! servo and is the only mode that walks like it, so it is the default.
//!
//! # Differences from MuJoCo
//! With the shipped spec (the lumped tail lying on the ground, `position_m = [-0.175, 0, -0.059]`)
//! the open-loop trot (200 RL steps, seed 0, `rat-bench rollout --backend B --terrain T --policy
//! trot`) gives, Bullet against MuJoCo (forward distance): flat 2.288 m at 0.122 m/s / 3.616 m at
//! 0.192 m/s, uphill 1.401 m then a fall / 2.895 m, planks 1.688 m passed / 0.341 m (falls at the
//! first plank), logs 1.677 m passed / 0.673 m (falls), stairs 1.444 m passed / 0.416 m (falls).
//! So Bullet meets the flat part of the authors' pattern and not the rest (the test
//! `tests/trot.rs` keeps the rest as an ignored target). The servos agree (conformance: the LF
//! knee's 0.3 rad step rises in 16.0 ms with 41.7 % overshoot in both) and the joints follow the
//! same trajectories; contact is the difference. Bullet's contacts are rigid, MuJoCo's soft (its
//! default `solref` 0.02 s): in Bullet the tail capsule carries the rear (hind-foot duty 33-39 %
//! instead of 70-80 %) and slides over the 1 cm edges, as it does in Rapier (see
//! `backends/rapier/README.md`). Giving the robot's Bullet contacts a compliance of 300 N/m,
//! 8 N s/m ([`ContactCompliance`], off by default; about MuJoCo's default for a quarter of the
//! robot's mass) brought flat to MuJoCo's figure before the tail was lowered, but made the robot
//! fall on the slope; the spec fixes neither contact compliance nor solver, so each engine keeps
//! its own, and the differences are reported (`rat-bench report`, `reports/transfer/`).
//!
//! The open-loop trot is sensitive: its heading drifts and small perturbations change the
//! outcome on obstacles; under the evaluation start noise (2 mm, 0.02 rad yaw, 0.01 rad per joint)
//! Bullet passes planks in 2 of 5 episodes and MuJoCo in 3 of 5. Runs are bit-identical for the
//! same settings, but the solver's fallback iterations move the figures
//! (`examples/terrain-sweep.rs --iterations N`).
//!
//! # The faithful twin
//! The faithful twin (`models/robot/rat-faithful.toml`) compiles to the same URDF layout plus one
//! revolute joint per passive knee and ankle (about `+y`, the model's range), cylinders for the
//! reels, and a foot-contact link named `<leg>_foot_contact` (the foot body is `<leg>_foot`).
//! What MuJoCo has natively and Bullet lacks is emulated between steps ([`faithful`]): joint
//! springs (torque control, damping implicit for the isolated joint as MuJoCo's Euler step),
//! armature (added to the passive links' inertia; the servos' is in their emulated law), the
//! tendons (closed form plus [`rat_core::tendon::LimitPenalty`] torques on reel and knee), and the
//! contact softness (`contactStiffness`/`contactDamping`, equal in statics). `impratio`, the
//! elliptic cone, `noslip_iterations`, `solimp`'s depth-dependent impedance and the soft joint
//! limits (Bullet's limits are hard) have no Bullet equivalent. [`ServoMode::ImplicitPd`] cannot
//! carry the tendon on the reel and is refused for it; a raw step of the faithful twin reads the
//! joint states and sends the full command (the springs need their torques every step). The
//! open-loop figures against MuJoCo and the authors' model are in
//! `models/reference/faithful-pybullet.txt` (`examples/faithful_reference.rs`), the step cost in
//! `examples/faithful_step_cost.rs`.
//!
//! Measured (10 noisy starts, against MuJoCo / the authors): flat 3.146 m at 0.167 m/s (2.939 m /
//! 2.951 m, 0.157 m/s), foot p95 front 20.93 / hind 7.09 mm (21.37 / 7.52, 21.18 / 7.33), IMU
//! trot mean 63.77 mm (64.33, 64.27), stairs stuck 10 of 10: the authors' pattern. It departs on
//! planks (stuck 8, fallen 2; MuJoCo 10 stuck), uphill (7 climbed, 3 fallen; MuJoCo 10) and logs
//! (4 passed, 6 stuck at 1.23-2.25 m; authors 0.48-1.10 m). The falls come with more roll (planks
//! p5/p95 -16.8/17.1 deg against MuJoCo's -10.9/9.3); Bullet's rigid contact instead of the mapped
//! softness changes which starts fall, not how many (planks 9 stuck, 1 fallen), nor the logs
//! (3 of 5 passed), which the rigid twin on PyBullet passes as well. The emulated servos carry the
//! passive knees' torques as reactions: without that the gram-scale thigh, held by Bullet's motor
//! only up to the 0.4 N m torque limit, was spun by the knee (the conformance trot diverged at
//! 0.4 s). Step cost on flat, standing: 1.19 ms against the rigid twin's 0.86 ms (1.38x), of which
//! the faithful layer's extra pybullet calls are 15 us; the rest is Bullet's larger multibody.
//!
//! # Step cost
//! `rat-bench bench-step --backend pybullet --terrain flat --json` (thread CPU time): raw
//! `stepSimulation` 13.2k steps/s, env steps 9.0k steps/s, `overhead_ratio` 1.46. The raw step
//! lets Bullet's own motors hold the last targets; the env step runs the emulated servo (joint
//! states read back and torques sent every step) and reads the IMU and contacts: that is
//! pybullet's own API work, not the binding's. The Rust-to-Python layer itself costs nothing
//! measurable: `cargo run --release -p rat-pybullet --example layer-cost` drives the same calls
//! from Rust and from a pure Python loop in the same interpreter, interleaved: median -1.5 % for
//! the full step and -1.8 % for the bare step (Rust slightly faster).
#![warn(missing_docs)]

mod backend;
pub mod canonical;
mod client;
pub mod contact;
mod engine;
pub mod faithful;
pub mod friction;
mod model;
pub mod python;
pub mod servo;
pub mod stdio;
pub mod urdf;
pub mod worker;

pub use backend::{
    ConstraintSolver, ContactCompliance, PyBulletBackend, PyBulletOptions, PyBulletSnapshot,
};
pub use engine::{Placement, PyBulletEngine};
pub use model::{PyBulletModel, RobotLink, TerrainBody, TerrainPrimitive};
pub use servo::ServoMode;
pub use worker::{PyBulletWorker, PyBulletWorkerSnapshot};
