//! Prints every `stride`-th physics step of the open-loop trot on one terrain: time, IMU position,
//! pitch and roll, joint errors, foot contacts. `-- [robot.toml] terrain [stride] [from_s] [to_s]`.
use rat_core::Env;
use rat_core::rollout::rollout;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use rat_mujoco::MujocoBackend;
use rat_policies::OpenLoopTrot;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let robot = if args.first().is_some_and(|a| a.ends_with(".toml")) {
        RobotSpec::load(args.remove(0))?
    } else {
        RobotSpec::shipped()
    };
    let terrain = args.first().cloned().unwrap_or_else(|| "flat".into());
    let stride: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let from: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let to: f64 = args
        .get(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(f64::INFINITY);
    let scene = CompiledScene::new(
        Scene {
            robot,
            terrain: TerrainSpec::named(&terrain)?,
        },
        EnvSpec::shipped(),
    )?;
    let mut env = Env::new(MujocoBackend::new(&scene)?, &scene);
    env.set_tracing(true);
    rollout(&mut env, &mut OpenLoopTrot::default(), 0, None)?;
    for (k, x) in env.trace().unwrap_or_default().iter().enumerate() {
        if k % stride != 0 || x.sim_time_s < from || x.sim_time_s > to {
            continue;
        }
        let (r, p, y) = x.orientation.euler_angles();
        let e: Vec<String> = (0..8)
            .map(|j| format!("{:+.3}", x.joint_positions[j] - x.joint_targets[j]))
            .collect();
        let c = x.foot_contacts.unwrap_or_default().map(u8::from);
        println!(
            "t {:.3} x {:+.4} y {:+.4} z {:.4} r {:+5.1} p {:+5.1} yaw {:+5.1} err [{}] c {:?}",
            x.sim_time_s,
            x.body_position_m.x,
            x.body_position_m.y,
            x.body_position_m.z,
            r.to_degrees(),
            p.to_degrees(),
            y.to_degrees(),
            e.join(" "),
            c
        );
    }
    Ok(())
}
