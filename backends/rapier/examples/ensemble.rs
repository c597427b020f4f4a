//! The open-loop trot is chaotic on rough terrain: one rollout can pass or fail on a rounding
//! difference. This runs it from `N` seeds with a small initial-state noise (1 mm, 0.5 deg, 0.005 rad
//! per joint) on every terrain and reports the spread, for a robot spec and solver settings.
//!
//! ```text
//! cargo run --release -p rat-rapier --example ensemble -- [--seeds N] [--robot robot.toml] [--law mujoco|be] [--pgs N] [--fbias 0|1] [--hz F] [--zeta Z]
//! ```
use rat_core::env::Env;
use rat_core::rollout::rollout;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;
use rat_rapier::{RapierBackend, RapierSettings, ServoLaw};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut s = RapierSettings::default();
    let mut robot = RobotSpec::shipped();
    let mut seeds = 10u64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--seeds" => seeds = val()?.parse()?,
            "--robot" => robot = RobotSpec::load(val()?)?,
            "--law" => {
                s.servo_law = if val()? == "be" {
                    ServoLaw::BackwardEuler
                } else {
                    ServoLaw::MujocoImplicitFast
                }
            }
            "--pgs" => s.pgs_iterations = val()?.parse()?,
            "--substeps" => s.substeps = val()?.parse()?,
            "--fbias" => s.friction_in_bias_pass = val()? == "1",
            "--hz" => s.contact_natural_frequency_hz = val()?.parse()?,
            "--zeta" => s.contact_damping_ratio = val()?.parse()?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let mut spec = EnvSpec::shipped();
    spec.episode.init_noise.position_xy_m = 0.001;
    spec.episode.init_noise.yaw_rad = 0.5f64.to_radians();
    spec.episode.init_noise.joint_rad = 0.005;
    println!("| terrain | distance min / median / max (m) | passed | fell |");
    println!("|---|---|---:|---:|");
    for t in TerrainSpec::NAMES {
        let scene = CompiledScene::new(
            Scene {
                robot: robot.clone(),
                terrain: TerrainSpec::named(t)?,
            },
            spec.clone(),
        )?;
        let run = |seed: u64| -> Result<(f64, bool, bool), String> {
            let b = RapierBackend::with_settings(&scene, s).map_err(|e| e.to_string())?;
            let mut env = Env::new(b, &scene);
            let r = rollout(&mut env, &mut OpenLoopTrot::default(), seed, None)
                .map_err(|e| e.to_string())?;
            Ok((r.distance_m, r.passed, r.terminated))
        };
        let results: Vec<Result<(f64, bool, bool), String>> = std::thread::scope(|sc| {
            let half = seeds / 2;
            let run = &run;
            let a = sc.spawn(move || (0..half).map(run).collect::<Vec<_>>());
            let mut out: Vec<_> = (half..seeds).map(run).collect();
            out.extend(a.join().expect("worker thread"));
            out
        });
        let mut d = vec![];
        let (mut passed, mut fell) = (0, 0);
        for r in results {
            let (dist, p, f) = r?;
            d.push(dist);
            passed += usize::from(p);
            fell += usize::from(f);
        }
        d.sort_by(f64::total_cmp);
        println!(
            "| {t} | {:.2} / {:.2} / {:.2} | {passed}/{seeds} | {fell}/{seeds} |",
            d[0],
            d[d.len() / 2],
            d[d.len() - 1]
        );
    }
    Ok(())
}
