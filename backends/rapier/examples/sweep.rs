//! The open-loop trot (a = 1, 200 RL steps, seed 0) on every terrain under chosen solver settings,
//! for measuring how the settings change the result.
//!
//! ```text
//! cargo run --release -p rat-rapier --example sweep -- [--law mujoco|be] [--substeps N] [--pgs N]
//!     [--stab N] [--lu M] [--hz F] [--zeta Z] [--fbias 0|1] [--recycle] [--terrain T] [--trace]
//!     [--robot robot.toml]
//! ```
use rat_core::env::Env;
use rat_core::rollout::rollout;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;
use rat_rapier::{RapierBackend, RapierSettings, ServoLaw};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut s = RapierSettings::default();
    let mut terrains: Vec<String> = TerrainSpec::NAMES.iter().map(|t| t.to_string()).collect();
    let mut trace = false;
    let mut robot = rat_core::spec::RobotSpec::shipped();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--law" => {
                s.servo_law = match val()?.as_str() {
                    "mujoco" => ServoLaw::MujocoImplicitFast,
                    "be" => ServoLaw::BackwardEuler,
                    other => return Err(format!("unknown law {other}").into()),
                }
            }
            "--substeps" => s.substeps = val()?.parse()?,
            "--fbias" => s.friction_in_bias_pass = val()? == "1",
            "--pgs" => s.pgs_iterations = val()?.parse()?,
            "--stab" => s.stabilization_iterations = val()?.parse()?,
            "--lu" => s.length_unit_m = val()?.parse()?,
            "--hz" => s.contact_natural_frequency_hz = val()?.parse()?,
            "--zeta" => s.contact_damping_ratio = val()?.parse()?,
            "--recycle" => s.contact_recycling = true,
            "--terrain" => terrains = vec![val()?],
            "--trace" => trace = true,
            "--robot" => robot = rat_core::spec::RobotSpec::load(val()?)?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    println!("settings: {s:?}");
    let model = rat_core::model::RobotModel::compile(&robot)?;
    let frames = model.body_frames(&[0.0; 8]);
    let com: rat_core::nalgebra::Vector3<f64> = model
        .bodies
        .iter()
        .zip(&frames)
        .map(|(b, (o, _))| (o + b.com) * b.mass_kg)
        .sum::<rat_core::nalgebra::Vector3<f64>>()
        / model.total_mass_kg();
    let hips = |leg: rat_core::leg::Leg| robot.hip_position(leg)[0];
    let mid = 0.5 * (hips(rat_core::leg::Leg::LF) + hips(rat_core::leg::Leg::LH));
    println!(
        "robot COM x {:.4} m (legs straight), hip midpoint x {:.4} m: COM {:.1} mm ahead of it",
        com.x,
        mid,
        (com.x - mid) * 1e3
    );
    println!("| terrain | distance (m) | mean speed (m/s) | passed | terminated | wall (s) |");
    println!("|---|---:|---:|---|---|---:|");
    for t in &terrains {
        let scene = CompiledScene::new(
            Scene {
                robot: robot.clone(),
                terrain: TerrainSpec::named(t)?,
            },
            EnvSpec::shipped(),
        )?;
        let mut env = Env::new(RapierBackend::with_settings(&scene, s)?, &scene);
        let t0 = Instant::now();
        let r = rollout(&mut env, &mut OpenLoopTrot::default(), 0, None)?;
        println!(
            "| {t} | {:.3} | {:.3} | {} | {} | {:.2} |",
            r.distance_m,
            r.mean_speed_mps,
            r.passed,
            r.termination.as_ref().map_or("-".into(), |t| t.to_string()),
            t0.elapsed().as_secs_f64()
        );
        if trace {
            for (k, p) in r.trajectory.iter().enumerate().step_by(8) {
                println!("  rl {k:3}: x {:.3} y {:.3} z {:.4}", p.x, p.y, p.z);
            }
        }
    }
    Ok(())
}
