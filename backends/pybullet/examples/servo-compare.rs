//! Measures which Bullet servo mode reproduces the spec's MuJoCo servo: the same robot, initial
//! state and joint targets in MuJoCo 3.17 (through the venv's `mujoco` package, loading the MuJoCo
//! backend's generated MJCF) and in each [`ServoMode`] of this backend.
//!
//! ```sh
//! cargo run --release -p rat-pybullet --example servo-compare -- [MJCF [robot.toml|shipped [terrain]]]
//! ```
//!
//! The MJCF defaults to `models/generated/mujoco/<terrain>.xml`; it must be the MuJoCo backend's
//! model of the same robot spec (default: the shipped one). `SCENARIOS=step,flat-trot` selects
//! scenarios. The ground scenario is called `flat-trot` whatever the terrain.
//!
//! Scenarios (joints start at the stand pose, trunk at the env's initial state):
//! - `step`: free fall from 1 m (no joint load), LF knee +0.3 rad and RH hip -0.3 rad target steps,
//!   0.15 s (the conformance kit's `servo_step`);
//! - `air-trot`: free fall from 20 m, 700 steps of the open-loop trot's targets;
//! - `flat-trot`: on the ground, 500 settle steps then 200 clusters of the trot.
//!
//! For each it prints the RMS joint-angle difference to MuJoCo (rad), the RMS tracking error
//! `q - target` (rad), the LF knee's 10-90 % rise time and overshoot in `step`, and the forward
//! distance in `flat-trot`.

use pyo3::prelude::*;
use rat_core::backend::{InitialState, PhysicsBackend};
use rat_core::env::Env;
use rat_core::leg::{JointKind, Leg, NUM_JOINTS, joint_index};
use rat_core::mapping::ActionMapper;
use rat_core::model::RobotModel;
use rat_core::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use rat_pybullet::{PyBulletBackend, PyBulletOptions, ServoMode, python};

/// A trajectory: joint angles, targets and trunk x per physics step.
#[derive(Default)]
struct Run {
    q: Vec<[f64; NUM_JOINTS]>,
    targets: Vec<[f64; NUM_JOINTS]>,
    x: Vec<f64>,
    /// Trunk frame position (m) and orientation per step.
    pose: Vec<(Vector3<f64>, UnitQuaternion<f64>)>,
}

/// Gait figures of a ground run from step `from` on: per-leg duty factor (foot point within
/// 0.5 mm of its resting height above the terrain), mean horizontal foot speed while touching
/// (m/s), mean and standard deviation of the trunk pitch (rad) and mean IMU height (m).
fn gait_figures(run: &Run, model: &RobotModel, terrain: &TerrainSpec, from: usize) -> String {
    let radius = match model.bodies[model.feet[0].body].geoms[model.feet[0].geom].shape {
        rat_core::model::GeomShape::Capsule { radius, .. } => radius,
        _ => 0.0,
    };
    let mut touch = [0usize; 4];
    let mut slip = [0.0f64; 4];
    let mut prev: Option<[Vector3<f64>; 4]> = None;
    let (mut pitch, mut pitch2, mut height, mut n) = (0.0, 0.0, 0.0, 0.0);
    for k in from..run.q.len() {
        let (p, r) = run.pose[k];
        let feet = model.feet_in_trunk(&run.q[k]).map(|f| p + r * f);
        for leg in 0..4 {
            let f = feet[leg];
            let ground = terrain.height_at(f.x, f.y);
            if f.z - ground <= radius + 5e-4 {
                touch[leg] += 1;
                if let Some(pr) = prev {
                    slip[leg] +=
                        ((f.x - pr[leg].x).powi(2) + (f.y - pr[leg].y).powi(2)).sqrt() / 0.002;
                }
            }
        }
        prev = Some(feet);
        let (_, pt, _) = r.euler_angles();
        pitch += pt;
        pitch2 += pt * pt;
        height += p.z;
        n += 1.0;
    }
    let duty: Vec<String> = touch
        .iter()
        .map(|t| format!("{:.0}", 100.0 * *t as f64 / n))
        .collect();
    let slips: Vec<String> = (0..4)
        .map(|l| format!("{:.3}", slip[l] / touch[l].max(1) as f64))
        .collect();
    let mp = pitch / n;
    format!(
        "duty % {} | slip m/s {} | pitch {:.3} +- {:.3} rad | IMU z {:.4} m",
        duty.join("/"),
        slips.join("/"),
        mp,
        (pitch2 / n - mp * mp).max(0.0).sqrt(),
        height / n
    )
}

fn targets_for(
    scenario: &str,
    k: usize,
    stand: &[f64; NUM_JOINTS],
    mapper: &ActionMapper,
    settle: usize,
) -> [f64; NUM_JOINTS] {
    match scenario {
        "step" => {
            let mut t = *stand;
            t[joint_index(Leg::LF, JointKind::Knee)] += 0.3;
            t[joint_index(Leg::RH, JointKind::Hip)] -= 0.3;
            t
        }
        "air-trot" => mapper
            .map(k as u64, [1.0; 4])
            .map(|m| m.targets)
            .unwrap_or(*stand),
        _ => {
            if k < settle {
                *stand
            } else {
                mapper
                    .map((k - settle) as u64, [1.0; 4])
                    .map(|m| m.targets)
                    .unwrap_or(*stand)
            }
        }
    }
}

fn scenario_setup(scenario: &str, init: &InitialState) -> (InitialState, usize) {
    let mut s = *init;
    match scenario {
        "step" => {
            s.body_position_m.z = 1.0;
            (s, 75)
        }
        "air-trot" => {
            s.body_position_m.z = 20.0;
            (s, 700)
        }
        _ => (s, 500 + 200 * 47),
    }
}

fn run_pybullet(
    scene: &CompiledScene,
    mode: ServoMode,
    scenario: &str,
) -> Result<Run, Box<dyn std::error::Error>> {
    let backend = PyBulletBackend::with_options(
        scene,
        PyBulletOptions {
            servo: mode,
            ..Default::default()
        },
    )?;
    let mut env = Env::new(backend, scene);
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let (start, n) = scenario_setup(scenario, &init);
    let b = env.backend_mut();
    b.reset(&start)?;
    let mut run = Run::default();
    for k in 0..n {
        let t = targets_for(scenario, k, &init.joint_targets, &mapper, 500);
        b.set_joint_targets(&t);
        b.step()?;
        let f = b.sensors()?;
        run.q.push(f.joint_positions);
        run.targets.push(t);
        run.x.push(f.imu_position_world.x);
        run.pose.push((f.imu_position_world, f.orientation));
    }
    Ok(run)
}

fn run_mujoco(py: Python<'_>, mjcf: &str, scene: &CompiledScene, scenario: &str) -> PyResult<Run> {
    let mj = py.import("mujoco")?;
    let model = mj
        .getattr("MjModel")?
        .call_method1("from_xml_path", (mjcf,))?;
    let data = mj.getattr("MjData")?.call1((&model,))?;
    let step = mj.getattr("mj_step")?;
    let forward = mj.getattr("mj_forward")?;
    // Mapping and initial state from the same env code (built over a throwaway backend).
    let backend = PyBulletBackend::new(scene)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    let env = Env::new(backend, scene);
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let (start, n) = scenario_setup(scenario, &init);
    let qpos = data.getattr("qpos")?;
    let p = start.body_position_m;
    let o = start.body_orientation;
    for (i, v) in [p.x, p.y, p.z, o.w, o.i, o.j, o.k].iter().enumerate() {
        qpos.set_item(i, *v)?;
    }
    for (j, q) in start.joint_angles.iter().enumerate() {
        qpos.set_item(7 + j, *q)?;
    }
    forward.call1((&model, &data))?;
    let ctrl = data.getattr("ctrl")?;
    let mut run = Run::default();
    for k in 0..n {
        let t = targets_for(scenario, k, &init.joint_targets, &mapper, 500);
        for (j, v) in t.iter().enumerate() {
            ctrl.set_item(j, *v)?;
        }
        step.call1((&model, &data))?;
        let q: Vec<f64> = data.getattr("qpos")?.call_method0("tolist")?.extract()?;
        run.q.push(std::array::from_fn(|j| q[7 + j]));
        run.targets.push(t);
        run.x.push(q[0]);
        run.pose.push((
            Vector3::new(q[0], q[1], q[2]),
            UnitQuaternion::new_normalize(Quaternion::new(q[3], q[4], q[5], q[6])),
        ));
    }
    Ok(run)
}

fn rms(a: &[[f64; NUM_JOINTS]], b: &[[f64; NUM_JOINTS]], from: usize) -> f64 {
    let mut s = 0.0;
    let mut n = 0.0f64;
    for (x, y) in a.iter().zip(b).skip(from) {
        for j in 0..NUM_JOINTS {
            s += (x[j] - y[j]).powi(2);
            n += 1.0;
        }
    }
    (s / n.max(1.0)).sqrt()
}

/// 10-90 % rise time (s) and overshoot (fraction of the step) of joint `j` stepping by `step`
/// (rad) to its target.
fn rise_overshoot(run: &Run, j: usize, step: f64, dt: f64) -> (f64, f64) {
    let target = run.targets[0][j];
    let start = target - step;
    let frac: Vec<f64> = run.q.iter().map(|q| (q[j] - start) / step).collect();
    let t10 = frac.iter().position(|f| *f >= 0.1).unwrap_or(0);
    let t90 = frac.iter().position(|f| *f >= 0.9).unwrap_or(frac.len());
    let peak = frac.iter().cloned().fold(f64::MIN, f64::max);
    ((t90 as f64 - t10 as f64) * dt, (peak - 1.0).max(0.0))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let terrain = args.get(3).map(String::as_str).unwrap_or("flat");
    let mjcf = args.get(1).cloned().unwrap_or_else(|| {
        format!(
            "{}/../../models/generated/mujoco/{terrain}.xml",
            env!("CARGO_MANIFEST_DIR")
        )
    });
    python::ensure()?;
    let mut scene = Scene::shipped(terrain)?;
    if let Some(path) = args.get(2).filter(|p| !p.is_empty() && *p != "shipped") {
        scene.robot = RobotSpec::load(path)?;
    }
    let model = RobotModel::compile(&scene.robot)?;
    let scene = CompiledScene::new(scene, EnvSpec::shipped())?;
    let only: Vec<String> = std::env::var("SCENARIOS")
        .map(|s| s.split(',').map(str::to_string).collect())
        .unwrap_or_default();
    let lf_knee = joint_index(Leg::LF, JointKind::Knee);
    println!(
        "| scenario | engine / servo mode | RMS q vs MuJoCo (rad) | RMS q - target (rad) | extra |"
    );
    println!("|---|---|---:|---:|---|");
    for scenario in ["step", "air-trot", "flat-trot"] {
        if !only.is_empty() && !only.iter().any(|o| o == scenario) {
            continue;
        }
        let reference = Python::attach(|py| run_mujoco(py, &mjcf, &scene, scenario))?;
        let from = if scenario == "flat-trot" { 500 } else { 0 };
        let extra = |run: &Run| -> String {
            match scenario {
                "step" => {
                    let (rise, over) = rise_overshoot(run, lf_knee, 0.3, 0.002);
                    format!(
                        "LF knee rise {:.1} ms, overshoot {:.0} %",
                        rise * 1e3,
                        over * 100.0
                    )
                }
                "flat-trot" => format!(
                    "distance {:.3} m | {}",
                    run.x.last().copied().unwrap_or(0.0) - run.x[499],
                    gait_figures(run, &model, scene.terrain(), 500)
                ),
                _ => String::new(),
            }
        };
        println!(
            "| {scenario} | MuJoCo 3.17 | 0 | {:.4} | {} |",
            rms(&reference.q, &reference.targets, from),
            extra(&reference)
        );
        for mode in ServoMode::ALL {
            let run = run_pybullet(&scene, mode, scenario)?;
            println!(
                "| {scenario} | pybullet {} | {:.4} | {:.4} | {} |",
                mode.name(),
                rms(&run.q, &reference.q, from),
                rms(&run.q, &run.targets, from),
                extra(&run)
            );
        }
    }
    Ok(())
}
