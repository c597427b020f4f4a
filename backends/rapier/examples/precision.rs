//! The f32 / f64 comparison: run once in each build and compare.
//!
//! ```text
//! cargo run --release -p rat-rapier --example precision                                  # f64
//! cargo run --release -p rat-rapier --no-default-features --features f32 --example precision
//! ```
//!
//! Prints the standing robot's height drift, contact-force noise and penetration, the servo
//! error of a 1 mrad step against the law, the trot on every terrain, whether two runs are
//! bit-identical, and the step rate.
use rat_core::backend::{InitialState, PhysicsBackend};
use rat_core::env::Env;
use rat_core::leg::{JointKind, Leg, joint_index};
use rat_core::nalgebra::{UnitQuaternion, Vector3};
use rat_core::rollout::rollout;
use rat_core::scene::CompiledScene;
use rat_core::spec::TerrainSpec;
use rat_policies::OpenLoopTrot;
use rat_rapier::{RapierBackend, RapierSettings};
use std::time::Instant;

fn backend(
    terrain: &str,
    s: RapierSettings,
) -> Result<(RapierBackend, InitialState, Env<RapierBackend>), Box<dyn std::error::Error>> {
    let scene = CompiledScene::shipped(terrain)?;
    let env = Env::new(RapierBackend::with_settings(&scene, s)?, &scene);
    let init = env.initial_state(0);
    Ok((RapierBackend::with_settings(&scene, s)?, init, env))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "rat-rapier precision: {}",
        if rat_rapier::DOUBLE_PRECISION {
            "f64"
        } else {
            "f32"
        }
    );
    // 1. Standing on flat ground for 6 s.
    let (mut b, init, _) = backend("flat", RapierSettings::default())?;
    b.reset(&init)?;
    b.set_joint_targets(&init.joint_targets);
    let weight = 0.338 * 9.81;
    let (mut z1, mut fz_sq, mut fz_n, mut pen) = (0.0, 0.0, 0.0, 0.0f64);
    for k in 0..3000 {
        b.step()?;
        if k == 499 {
            z1 = b.sensors()?.imu_position_world.z;
        }
        if k >= 500 {
            let fz: f64 = b.foot_normal_forces().iter().sum();
            fz_sq += (fz - weight).powi(2);
            fz_n += 1.0;
            pen = pen.max(b.max_penetration_m());
        }
    }
    let f = b.sensors()?;
    println!(
        "standing 1-6 s: IMU height drift {:.3e} m, xy drift {:.3e} m, total foot force RMS deviation from the weight {:.3e} N, max penetration {:.3e} m",
        f.imu_position_world.z - z1,
        (f.imu_position_world.xy() - init.body_position_m.xy()).norm(),
        (fz_sq / fz_n).sqrt(),
        pen
    );
    // 2. A 1 mrad knee step on the fixed stand: the servo's tracking noise floor.
    let stand = RapierSettings {
        fixed_trunk: true,
        ..RapierSettings::default()
    };
    let (mut b, mut init, _) = backend("flat", stand)?;
    init.body_position_m = Vector3::new(0.0, 0.0, 1.0);
    init.body_orientation = UnitQuaternion::identity();
    b.reset(&init)?;
    let j = joint_index(Leg::LF, JointKind::Knee);
    let mut t = init.joint_targets;
    t[j] += 1e-3;
    b.set_joint_targets(&t);
    for _ in 0..500 {
        b.step()?;
    }
    let q = b.sensors()?.joint_positions[j];
    println!(
        "fixed stand, 1 mrad knee step, after 1 s: error {:.3e} rad (the gravity load over kp)",
        q - t[j]
    );
    // 3. The trot on every terrain, twice, and the step rate.
    for terrain in TerrainSpec::NAMES {
        let mut runs = vec![];
        let mut wall = 0.0;
        for _ in 0..2 {
            let (_, _, mut env) = backend(terrain, RapierSettings::default())?;
            let t0 = Instant::now();
            let r = rollout(&mut env, &mut OpenLoopTrot::default(), 0, None)?;
            wall += t0.elapsed().as_secs_f64();
            runs.push(r);
        }
        let same = runs[0]
            .trajectory
            .iter()
            .zip(&runs[1].trajectory)
            .all(|(a, b)| {
                a.iter()
                    .zip(b.iter())
                    .all(|(x, y)| x.to_bits() == y.to_bits())
            });
        let r = &runs[0];
        println!(
            "{terrain:7} trot: {:.4} m, {:.4} m/s, passed {}, {:?}; bit-identical rerun: {same}; {:.0} physics steps/s",
            r.distance_m,
            r.mean_speed_mps,
            r.passed,
            r.termination,
            2.0 * r.physics_steps as f64 / wall
        );
    }
    Ok(())
}
