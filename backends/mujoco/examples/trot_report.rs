//! Open-loop trot diagnostics on the shipped terrains for a robot spec file (default: the shipped
//! one): distance, speed, largest body pitch and roll, lowest IMU height, largest joint tracking
//! error and each foot's duty factor (% of walking time in contact).
//!
//! `cargo run --release -p rat-mujoco --example trot_report -- [robot.toml] [terrain ...]`
//!
//! - `SEEDS=n`: instead, n episodes per terrain from starts perturbed by up to 2 mm, 0.02 rad of
//!   yaw and 0.01 rad per joint (seeds 0..n), listing each distance (`F` = fell).
//! - `RAMP=n`: ramp the action from 0 to 1 over the first n RL steps instead of a = 1 throughout.
use rat_core::error::PolicyError;
use rat_core::policy::Policy;
use rat_core::rollout::rollout;
use rat_core::scene::CompiledScene;
use rat_core::spec::ActionSpace;
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use rat_core::{Env, PhysicsBackend};
use rat_mujoco::MujocoBackend;

/// `a = min(1, k / ramp)` at RL step `k` (`RAMP=n`; `a = 1` from the start when unset).
struct Ramp {
    ramp: f64,
    k: f64,
}

impl Policy for Ramp {
    fn name(&self) -> &str {
        "ramp"
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Hierarchical
    }
    fn reset(&mut self) {
        self.k = 0.0;
    }
    fn act(&mut self, _: &[f64], action: &mut [f64]) -> Result<(), PolicyError> {
        self.k += 1.0;
        action.fill((self.k / self.ramp).min(1.0));
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let robot = match args.first() {
        Some(p) if p.ends_with(".toml") => RobotSpec::load(p)?,
        _ => RobotSpec::shipped(),
    };
    let terrains: Vec<String> = args
        .iter()
        .filter(|a| !a.ends_with(".toml"))
        .cloned()
        .collect();
    let terrains = if terrains.is_empty() {
        TerrainSpec::NAMES.iter().map(|s| s.to_string()).collect()
    } else {
        terrains
    };
    for t in terrains {
        let scene = Scene {
            robot: robot.clone(),
            terrain: TerrainSpec::named(&t)?,
        };
        let ramp: f64 = std::env::var("RAMP")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.0);
        let mut spec = EnvSpec::shipped();
        let seeds: u64 = std::env::var("SEEDS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0);
        if seeds > 0 {
            // Robustness: the same terrain from slightly perturbed starts.
            spec.episode.init_noise.position_xy_m = 0.002;
            spec.episode.init_noise.yaw_rad = 0.02;
            spec.episode.init_noise.joint_rad = 0.01;
            let mut line = String::new();
            let (mut falls, mut passes, mut dsum) = (0, 0, 0.0);
            let scene = CompiledScene::new(scene, spec)?;
            for seed in 0..seeds {
                let mut env = Env::new(MujocoBackend::new(&scene)?, &scene);
                let s = rollout(
                    &mut env,
                    &mut Ramp {
                        ramp: ramp.max(1e-9),
                        k: 0.0,
                    },
                    seed,
                    None,
                )?;
                falls += usize::from(s.terminated);
                passes += usize::from(s.passed);
                dsum += s.distance_m;
                line.push_str(&format!(
                    " {:.2}{}",
                    s.distance_m,
                    if s.terminated { "F" } else { "" }
                ));
            }
            println!(
                "{t:7} mean {:.3} m  passed {passes}/{seeds}  fell {falls}/{seeds} :{line}",
                dsum / seeds as f64
            );
            continue;
        }
        let scene = CompiledScene::new(scene, spec)?;
        let mut env = Env::new(MujocoBackend::new(&scene)?, &scene);
        env.set_tracing(true);
        let s = rollout(
            &mut env,
            &mut Ramp {
                ramp: ramp.max(1e-9),
                k: 0.0,
            },
            0,
            None,
        )?;
        let trace = env.trace().unwrap_or_default();
        let (mut pitch_max, mut roll_max, mut track, mut n) = (0.0f64, 0.0f64, 0.0f64, 0usize);
        let mut duty = [0usize; 4];
        let mut min_z = f64::INFINITY;
        for x in trace.iter().filter(|x| x.rl_step > 0) {
            let (r, p, _) = x.orientation.euler_angles();
            pitch_max = pitch_max.max(p.abs());
            roll_max = roll_max.max(r.abs());
            min_z = min_z.min(x.body_position_m.z);
            for j in 0..8 {
                track = track.max((x.joint_positions[j] - x.joint_targets[j]).abs());
            }
            if let Some(c) = x.foot_contacts {
                for k in 0..4 {
                    duty[k] += usize::from(c[k]);
                }
            }
            n += 1;
        }
        let b = env.backend_mut();
        let f = b.sensors()?;
        println!(
            "{t:7} dist {:6.3} m  speed {:.4} m/s  passed {:5}  term {:?}  |pitch|max {:5.1} deg  |roll|max {:5.1} deg  min z {:.4}  track err max {:.4} rad  duty {:?}  final z {:.4}",
            s.distance_m,
            s.mean_speed_mps,
            s.passed,
            s.termination,
            pitch_max.to_degrees(),
            roll_max.to_degrees(),
            min_z,
            track,
            duty.map(|d| (100 * d / n.max(1)) as u32),
            f.imu_position_world.z
        );
    }
    Ok(())
}
