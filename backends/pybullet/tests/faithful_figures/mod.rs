//! The open-loop figures of `scripts/authors_reference.py` measured on the faithful twin in
//! PyBullet, with the harness's definitions: `a = 1` on every leg, 500 settle steps on the stand
//! command, then 200 clusters of 47 physics steps; distance = the IMU's forward progress from the
//! end of the settle; fallen = the IMU below 0.04 m above the terrain at the end of a cluster;
//! passed = the IMU crossed the terrain's finish line; stuck = neither. The flat figures pool the
//! physics steps of all starts from the second gait cycle on: the foot site's height (on the foot
//! capsule's axis) above the ground, the IMU height, trunk pitch and roll, the tendons' stretch past
//! their maximum length.
//!
//! Terrains are the shipped ones with every obstacle and the finish line moved 0.045 m farther,
//! which puts them where the authors' scenes have them relative to the robot's start
//! (`docs/authors-model.md`, section 16.4).
#![allow(dead_code)]

use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, InitNoiseSpec, RobotSpec, Scene, TerrainSpec};
use rat_core::{Env, PhysicsBackend};
use rat_pybullet::{PyBulletBackend, PyBulletModel, PyBulletOptions};
use std::sync::Arc;

/// Offset of the authors' obstacles relative to ours (m).
pub const AUTHORS_OFFSET_M: f64 = 0.045;

/// The faithful twin on a shipped terrain in the authors' placement, with the evaluation noise.
pub fn scene(terrain: &str) -> CompiledScene {
    let mut t = TerrainSpec::named(terrain).unwrap();
    for o in &mut t.obstacles {
        o.position_m[0] += AUTHORS_OFFSET_M;
    }
    t.finish_line_x_m += AUTHORS_OFFSET_M;
    let mut env = EnvSpec::faithful();
    env.episode.init_noise = InitNoiseSpec::evaluation();
    CompiledScene::new(
        Scene {
            robot: RobotSpec::faithful(),
            terrain: t,
        },
        env,
    )
    .unwrap()
}

/// One episode's outcome and samples.
#[derive(Debug, Clone, Default)]
pub struct Episode {
    /// IMU forward progress from the end of the settle (m).
    pub distance_m: f64,
    /// Distance over gait time (m/s).
    pub speed_mps: f64,
    /// Mean IMU height over the last 100 settle steps (m).
    pub imu_stand_m: f64,
    /// `"passed"`, `"stuck"` or `"fallen"`.
    pub status: &'static str,
    /// Pooled trot samples (second gait cycle on): IMU height above the terrain (m).
    pub imu_z: Vec<f64>,
    /// Foot site heights above the terrain, front legs (m).
    pub front_z: Vec<f64>,
    /// Foot site heights above the terrain, hind legs (m).
    pub hind_z: Vec<f64>,
    /// Trunk pitch (rad, + nose down).
    pub pitch: Vec<f64>,
    /// Trunk roll (rad).
    pub roll: Vec<f64>,
    /// Tendon length minus its maximum, front legs (m).
    pub front_ten: Vec<f64>,
    /// Tendon length minus its maximum, hind legs (m).
    pub hind_ten: Vec<f64>,
}

/// Runs one episode of `rl_steps` clusters from `seed`.
pub fn episode(
    scene: &CompiledScene,
    model: &Arc<PyBulletModel>,
    seed: u64,
    rl_steps: u32,
) -> Episode {
    let mut env = Env::new(PyBulletBackend::from_model(model.clone()).unwrap(), scene);
    let init = env.initial_state(seed);
    let mapper = scene.mapper().clone();
    let stand = scene.stand();
    let settle = scene.env().episode.settle_steps;
    let n_cycle = u64::from(scene.cluster().steps_per_cycle());
    let n_step = scene.cluster().n_step();
    let terrain = scene.terrain().clone();
    let fall = scene.env().episode.fall_height_m;
    let robot = scene.model().clone();
    let foot_sites: Vec<(usize, rat_core::nalgebra::Point3<f64>)> = ["LF", "RF", "LH", "RH"]
        .iter()
        .map(|l| {
            let s = robot
                .sites
                .iter()
                .find(|s| s.name == format!("{l}_foot_point"))
                .unwrap();
            (s.body, s.position.into())
        })
        .collect();
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    b.set_joint_targets(&stand);
    let mut stand_z = vec![];
    for _ in 0..settle {
        b.step().unwrap();
        stand_z.push(b.sensors().unwrap().imu_position_world.z);
    }
    let start = b.sensors().unwrap().imu_position_world;
    let mut ep = Episode {
        imu_stand_m: stand_z[stand_z.len() - 100..].iter().sum::<f64>() / 100.0,
        status: "stuck",
        ..Episode::default()
    };
    let mut k = 0u64;
    let mut last = start;
    let mut passed = false;
    let mut poses = vec![];
    for _ in 0..rl_steps {
        for _ in 0..n_step {
            let m = mapper.map(k, [1.0; 4]).unwrap();
            b.set_joint_targets(&m.targets);
            b.step().unwrap();
            k += 1;
            let f = b.sensors().unwrap();
            last = f.imu_position_world;
            passed |= last.x >= terrain.finish_line_x_m;
            if k >= n_cycle {
                ep.imu_z.push(last.z - terrain.height_at(last.x, last.y));
                let (roll, pitch, _) = f.orientation.euler_angles();
                ep.pitch.push(pitch);
                ep.roll.push(roll);
                b.body_poses(&robot, &mut poses).unwrap();
                for (i, (body, site)) in foot_sites.iter().enumerate() {
                    let p = poses[*body] * site;
                    let h = p.z - terrain.height_at(p.x, p.y);
                    if i < 2 {
                        ep.front_z.push(h)
                    } else {
                        ep.hind_z.push(h)
                    }
                }
                let passive = b.passive_states();
                for (i, t) in robot.tendons.iter().enumerate() {
                    let x = t
                        .closed_form
                        .length_m(f.joint_positions[t.reel_joint], passive[t.knee_joint][0])
                        - t.length_max_m;
                    if i < 2 {
                        ep.front_ten.push(x)
                    } else {
                        ep.hind_ten.push(x)
                    }
                }
            }
        }
        if last.z - terrain.height_at(last.x, last.y) < fall {
            ep.status = "fallen";
            break;
        }
    }
    if ep.status != "fallen" && passed {
        ep.status = "passed";
    }
    ep.distance_m = last.x - start.x;
    ep.speed_mps = ep.distance_m / (k as f64 * scene.timestep_s());
    ep
}

/// NumPy's default (linear) percentile `p` (0-100) of `x`.
pub fn pct(x: &[f64], p: f64) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let r = p / 100.0 * (v.len() - 1) as f64;
    let (i, f) = (r.floor() as usize, r - r.floor());
    if i + 1 < v.len() {
        v[i] * (1.0 - f) + v[i + 1] * f
    } else {
        v[i]
    }
}

/// The options of the figures: the defaults, or `RAT_PB_CONTACT=<stiffness N/m>,<damping N s/m>`
/// / `RAT_PB_CONTACT=rigid` to measure the mapped contact softness's share (diagnostics only).
pub fn options() -> PyBulletOptions {
    let mut o = PyBulletOptions::default();
    if let Ok(v) = std::env::var("RAT_PB_CONTACT") {
        let parts: Vec<f64> = v.split(',').filter_map(|x| x.parse().ok()).collect();
        if parts.len() == 2 {
            o.contact_compliance = Some(rat_pybullet::ContactCompliance {
                stiffness_n_per_m: parts[0],
                damping_ns_per_m: parts[1],
            });
        }
    }
    if let Ok(v) = std::env::var("RAT_PB_ITER") {
        o.solver_iterations = v.parse().unwrap_or(o.solver_iterations);
    }
    o
}

/// Runs `seeds` on `terrain`.
pub fn episodes(terrain: &str, seeds: std::ops::Range<u64>, rl_steps: u32) -> Vec<Episode> {
    let scene = scene(terrain);
    let model = Arc::new(PyBulletModel::compile(&scene, options()).unwrap());
    seeds
        .map(|s| episode(&scene, &model, s, rl_steps))
        .collect()
}

/// Pools the samples of several episodes.
pub fn pool(eps: &[Episode]) -> Episode {
    let mut p = Episode::default();
    for e in eps {
        p.imu_z.extend(&e.imu_z);
        p.front_z.extend(&e.front_z);
        p.hind_z.extend(&e.hind_z);
        p.pitch.extend(&e.pitch);
        p.roll.extend(&e.roll);
        p.front_ten.extend(&e.front_ten);
        p.hind_ten.extend(&e.hind_ten);
    }
    p
}

/// The reference data file, `models/reference/authors-open-loop.json`.
pub fn reference() -> serde_json::Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/reference/authors-open-loop.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The published model's summary on `terrain` (MuJoCo 3.17).
pub fn published(terrain: &str) -> serde_json::Value {
    let r = reference();
    let run = r["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|run| {
            run["mujoco"] == "3.17.0"
                && run["variants"]["published"]["terrains"][terrain].is_object()
        })
        .unwrap();
    run["variants"]["published"]["terrains"][terrain]["summary"].clone()
}

/// Figures of a set of episodes, as text (lengths in mm, angles in deg).
pub fn describe(terrain: &str, eps: &[Episode]) -> String {
    let d: Vec<f64> = eps.iter().map(|e| e.distance_m).collect();
    let count = |s: &str| eps.iter().filter(|e| e.status == s).count();
    let n = eps.len() as f64;
    let mut out = format!(
        "{terrain}: {} starts, passed {} stuck {} fallen {}; distance mean {:.3} m ({:.3} to {:.3}); speed {:.4} m/s; IMU standing {:.2} mm",
        eps.len(),
        count("passed"),
        count("stuck"),
        count("fallen"),
        d.iter().sum::<f64>() / n,
        d.iter().cloned().fold(f64::INFINITY, f64::min),
        d.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        eps.iter().map(|e| e.speed_mps).sum::<f64>() / n,
        1e3 * eps.iter().map(|e| e.imu_stand_m).sum::<f64>() / n,
    );
    let p = pool(eps);
    if !p.imu_z.is_empty() {
        let at = |v: &[f64]| v.iter().filter(|x| **x >= 0.0).count() as f64 / v.len() as f64;
        let mm = |v: &[f64], q: f64| 1e3 * pct(v, q);
        let deg = |v: &[f64], q: f64| pct(v, q).to_degrees();
        out += &format!(
            "\n  foot height p5/p50/p95 front {:.2}/{:.2}/{:.2} mm, hind {:.2}/{:.2}/{:.2} mm; IMU trot mean {:.2}, p5 {:.2}, p95 {:.2} mm; pitch p5/p95 {:.2}/{:.2} deg; roll p5/p95 {:.2}/{:.2} deg; tendon at its limit front {:.3}, hind {:.3}",
            mm(&p.front_z, 5.0),
            mm(&p.front_z, 50.0),
            mm(&p.front_z, 95.0),
            mm(&p.hind_z, 5.0),
            mm(&p.hind_z, 50.0),
            mm(&p.hind_z, 95.0),
            1e3 * p.imu_z.iter().sum::<f64>() / p.imu_z.len() as f64,
            mm(&p.imu_z, 5.0),
            mm(&p.imu_z, 95.0),
            deg(&p.pitch, 5.0),
            deg(&p.pitch, 95.0),
            deg(&p.roll, 5.0),
            deg(&p.roll, 95.0),
            at(&p.front_ten),
            at(&p.hind_ten),
        );
    }
    out
}
