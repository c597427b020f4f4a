//! Static friction check: the robot stands still on the 10 degree slope (foot friction 1.4, far
//! above tan 10 deg = 0.18), so it must not creep. Prints the drift of the IMU over 4 s after
//! 1 s of settling, for the solver settings given.
//!
//! ```text
//! cargo run --release -p rat-rapier --example creep -- [--fbias 0|1] [--pgs N] [--substeps N]
//! ```
use rat_core::backend::{InitialState, PhysicsBackend};
use rat_core::env::Env;
use rat_core::model::GeomShape;
use rat_core::nalgebra::{UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use rat_rapier::{RapierBackend, RapierSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut s = RapierSettings::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--fbias" => s.friction_in_bias_pass = val()? == "1",
            "--pgs" => s.pgs_iterations = val()?.parse()?,
            "--substeps" => s.substeps = val()?.parse()?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let scene = CompiledScene::shipped("uphill")?;
    let env = Env::new(RapierBackend::with_settings(&scene, s)?, &scene);
    let stand = env.initial_state(0).joint_targets;
    let model = env.model().clone();
    let terrain = env.terrain().clone();
    let rot = UnitQuaternion::from_euler_angles(0.0, -10f64.to_radians(), 0.0);
    let radius = match model.bodies[model.feet[0].body].geoms[model.feet[0].geom].shape {
        GeomShape::Capsule { radius, .. } => radius,
        _ => 0.0,
    };
    let x0 = 1.0;
    let z = model
        .feet_in_trunk(&stand)
        .iter()
        .map(|f| {
            let w = rot * f;
            terrain.height_at(x0 + w.x, w.y) - w.z + radius
        })
        .fold(f64::NEG_INFINITY, f64::max)
        + 0.001;
    let init = InitialState {
        body_position_m: Vector3::new(x0, 0.0, z),
        body_orientation: rot,
        joint_angles: stand,
        joint_targets: stand,
    };
    let mut b = env.into_backend();
    b.reset(&init)?;
    for _ in 0..500 {
        b.step()?;
    }
    let p0 = b.sensors()?.imu_position_world;
    for _ in 0..2000 {
        b.step()?;
    }
    let p1 = b.sensors()?.imu_position_world;
    let d = p1 - p0;
    println!(
        "settings {:?}: drift over 4 s {:.3} mm (x {:.3}, z {:.3}); foot forces {:.3?} N",
        (s.friction_in_bias_pass, s.pgs_iterations, s.substeps),
        d.norm() * 1e3,
        d.x * 1e3,
        d.z * 1e3,
        b.foot_normal_forces()
    );
    Ok(())
}
