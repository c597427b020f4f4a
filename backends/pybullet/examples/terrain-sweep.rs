//! The open-loop trot (a = 1, 200 RL steps, seed 0) on every shipped terrain with chosen backend
//! options and robot spec: the tool behind the report's sensitivity figures.
//!
//! ```sh
//! cargo run --release -p rat-pybullet --example terrain-sweep -- \
//!     [--servo emulated|implicit_pd|explicit_torque] [--iterations N] [--solver si|dantzig] \
//!     [--compliance STIFFNESS,DAMPING] [--robot path/to/rat.toml] [--terrains flat,uphill]
//! ```
//!
//! Prints one Markdown row per terrain: distance (m), mean speed (m/s), passed, termination, the
//! feet's contact duty factors (% of physics steps with a touching contact, LF/RF/LH/RH) and the
//! wall time.
use rat_core::env::Env;
use rat_core::rollout::rollout;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;
use rat_pybullet::{ContactCompliance, PyBulletBackend, PyBulletOptions, ServoMode};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut options = PyBulletOptions::default();
    let mut robot = RobotSpec::shipped();
    let mut robot_label = "shipped".to_string();
    let mut terrains: Vec<String> = TerrainSpec::NAMES.iter().map(|s| s.to_string()).collect();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "--servo" => options.servo = value()?.parse::<ServoMode>()?,
            "--iterations" => options.solver_iterations = value()?.parse()?,
            "--solver" => {
                options.constraint_solver = value()?.parse::<rat_pybullet::ConstraintSolver>()?
            }
            "--compliance" => {
                let v = value()?;
                let (k, c) = v
                    .split_once(',')
                    .ok_or("--compliance takes STIFFNESS,DAMPING")?;
                options.contact_compliance = Some(ContactCompliance {
                    stiffness_n_per_m: k.parse()?,
                    damping_ns_per_m: c.parse()?,
                    restitution: 0.0,
                });
            }
            "--robot" => {
                let path = value()?;
                robot = RobotSpec::load(path)?;
                robot_label = path.clone();
            }
            "--terrains" => terrains = value()?.split(',').map(str::to_string).collect(),
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    println!("options: {options:?}, robot: {robot_label}");
    println!(
        "| terrain | distance (m) | mean speed (m/s) | lateral y (m) | passed | ended | foot duty % | wall (s) |\n|---|---:|---:|---:|---|---|---|---:|"
    );
    for name in &terrains {
        let scene = CompiledScene::new(
            Scene {
                robot: robot.clone(),
                terrain: TerrainSpec::named(name)?,
            },
            EnvSpec::shipped(),
        )?;
        let mut env = Env::new(PyBulletBackend::with_options(&scene, options)?, &scene);
        env.set_tracing(true);
        let t0 = std::time::Instant::now();
        let s = rollout(&mut env, &mut OpenLoopTrot::default(), 0, None)?;
        let wall = t0.elapsed().as_secs_f64();
        let trace = env.trace().unwrap_or(&[]);
        let walking: Vec<_> = trace.iter().filter(|t| t.rl_step > 0).collect();
        let duty: Vec<String> = (0..4)
            .map(|l| {
                let n = walking
                    .iter()
                    .filter(|t| t.foot_contacts.is_some_and(|c| c[l]))
                    .count();
                format!("{:.0}", 100.0 * n as f64 / walking.len().max(1) as f64)
            })
            .collect();
        println!(
            "| {name} | {:.3} | {:.4} | {:+.3} | {} | {} | {} | {wall:.1} |",
            s.distance_m,
            s.mean_speed_mps,
            s.trajectory
                .last()
                .map(|p| p.y - s.trajectory[0].y)
                .unwrap_or(0.0),
            s.passed,
            s.termination
                .as_ref()
                .map(|t| t.to_string())
                .unwrap_or_else(|| if s.truncated {
                    "time limit".into()
                } else {
                    "-".into()
                }),
            duty.join("/")
        );
    }
    Ok(())
}
