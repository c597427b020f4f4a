//! Gait diagnostics of the open-loop trot on one terrain: which geoms touch the terrain and how
//! hard, foot slip during stance, duty factors, servo tracking, trunk attitude.
//!
//! ```text
//! cargo run --release -p rat-rapier --example diagnose -- [terrain] [--law mujoco|be] [--pgs N] [--substeps N] [--hz F] [--zeta Z]
//! ```
// Rapier's scalar is f64 in the default build, so its `as f64` casts are no-ops there.
#![allow(clippy::unnecessary_cast)]
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::spec::{EnvSpec, Scene};
use rat_rapier::{RapierBackend, RapierSettings, ServoLaw};
use std::collections::BTreeMap;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut terrain = "flat".to_string();
    let mut s = RapierSettings::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--law" => {
                s.servo_law = if val()? == "be" {
                    ServoLaw::BackwardEuler
                } else {
                    ServoLaw::MujocoImplicitFast
                }
            }
            "--fbias" => s.friction_in_bias_pass = val()? == "1",
            "--pgs" => s.pgs_iterations = val()?.parse()?,
            "--substeps" => s.substeps = val()?.parse()?,
            "--hz" => s.contact_natural_frequency_hz = val()?.parse()?,
            "--zeta" => s.contact_damping_ratio = val()?.parse()?,
            t => terrain = t.to_string(),
        }
    }
    let scene = Scene::shipped(&terrain)?;
    let spec = EnvSpec::shipped();
    let env = Env::new(RapierBackend::with_settings(&scene, s)?, &scene, &spec)?;
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let mut b = env.into_backend();
    b.reset(&init)?;
    b.set_joint_targets(&init.joint_targets);
    for _ in 0..spec.episode.settle_steps {
        b.step()?;
    }
    let f0 = b.sensors()?;
    println!(
        "after settling: IMU at {:.4?}, foot forces {:.3?} N (weight {:.3} N)",
        f0.imu_position_world,
        b.foot_normal_forces(),
        0.338 * 9.81
    );
    let steps = 200 * 47;
    let dt = b.timestep();
    let mut touch: BTreeMap<String, (u64, f64)> = BTreeMap::new();
    let mut stance = [0u64; 4];
    let mut slip = [0.0f64; 4];
    let mut prev_feet = b.foot_positions();
    // Per foot: the loaded contact point of the previous step in the foot collider's frame.
    let mut anchor: [Option<rat_rapier::rapier::math::Vector>; 4] = [None; 4];
    let mut material_slip = [0.0f64; 4];
    let mut material_n = [0u64; 4];
    // Friction usage |F_t| / F_n of loaded foot contacts, split by whether the foot then slid.
    let mut ratio_slid = (0.0f64, 0u64);
    let mut ratio_stuck = (0.0f64, 0u64);
    let mut ratio_prev: [Option<f64>; 4] = [None; 4];
    let mut anchor_world: [Option<rat_rapier::rapier::math::Vector>; 4] = [None; 4];
    let mut track_sq = 0.0;
    // Contact share and mean normal force per phase bin (16 bins, swing = bins 0-7), front / hind.
    let mut bins = [[(0u64, 0u64, 0.0f64); 16]; 2];
    let mut pitch_sum = 0.0;
    let mut max_pen: f64 = 0.0;
    for k in 0..steps {
        let m = mapper.map(k, [1.0; 4])?;
        b.set_joint_targets(&m.targets);
        if let Err(e) = b.step() {
            println!("step {k}: {e}");
            break;
        }
        let f = b.sensors()?;
        for c in b.contacts() {
            let e = touch
                .entry(format!("{} on {}", c.robot_geom, c.terrain))
                .or_default();
            e.0 += 1;
            e.1 += c.normal_force_n;
        }
        max_pen = max_pen.max(b.max_penetration_m());
        let feet = b.foot_positions();
        let forces = b.foot_normal_forces();
        for i in 0..4 {
            if forces[i] > 0.0 {
                stance[i] += 1;
                let d = feet[i] - prev_feet[i];
                slip[i] += (d.x * d.x + d.y * d.y).sqrt();
            }
        }
        prev_feet = feet;
        for (i, phi) in [0.0, 0.5, 0.5, 0.0].iter().enumerate() {
            let ph = ((k % 376) as f64 / 376.0 + phi).fract();
            let bin = &mut bins[i / 2][(ph * 16.0) as usize];
            bin.0 += 1;
            if forces[i] > 0.0 {
                bin.1 += 1;
                bin.2 += forces[i];
            }
        }
        let w = b.world();
        for i in 0..4 {
            let foot = foot_colliders(&b)[i];
            let pose = *w.colliders[foot].position();
            if let Some(a) = anchor[i] {
                let now = pose * a;
                // `anchor` was stored with the previous pose; `prev_world` is where it was.
                let d = now - prev_world(&anchor_world, i);
                let sl = ((d.x * d.x + d.y * d.y) as f64).sqrt();
                material_slip[i] += sl;
                material_n[i] += 1;
                if let Some(r) = ratio_prev[i] {
                    if sl / dt > 0.02 {
                        ratio_slid.0 += r;
                        ratio_slid.1 += 1;
                    } else {
                        ratio_stuck.0 += r;
                        ratio_stuck.1 += 1;
                    }
                }
            }
            anchor[i] = None;
            ratio_prev[i] = None;
            let (mut n_imp, mut t_imp) = (0.0f64, 0.0f64);
            for pair in w.narrow_phase.contact_pairs_with(foot) {
                for m in pair.solver_manifolds() {
                    for pt in &m.points {
                        n_imp += pt.data.impulse as f64;
                        t_imp += (pt.data.tangent_impulse.x.powi(2)
                            + pt.data.tangent_impulse.y.powi(2))
                        .sqrt() as f64;
                    }
                }
                for m in pair.manifolds() {
                    for pt in &m.points {
                        if pt.data.impulse > 0.0 {
                            let local = if pair.collider1 == foot {
                                pt.local_p1
                            } else {
                                pt.local_p2
                            };
                            anchor[i] = Some(local);
                        }
                    }
                }
            }
            anchor_world[i] = anchor[i].map(|a| pose * a);
            if n_imp > 0.0 {
                ratio_prev[i] = Some(t_imp / n_imp);
            }
        }
        for j in 0..8 {
            track_sq += (f.joint_positions[j] - m.targets[j]).powi(2);
        }
        let (_, pitch, _) = f.orientation.euler_angles();
        pitch_sum += pitch;
    }
    let f = b.sensors()?;
    println!("terrain {terrain}: final IMU {:.3?}", f.imu_position_world);
    println!("contacts (share of steps, mean normal force while touching):");
    for (k, (n, fz)) in &touch {
        println!(
            "  {k:28} {:6.1} %  {:.3} N",
            100.0 * *n as f64 / steps as f64,
            fz / *n as f64
        );
    }
    for (i, leg) in ["LF", "RF", "LH", "RH"].iter().enumerate() {
        println!(
            "  {leg}: duty factor {:.2}, mean slip speed in stance {:.4} m/s",
            stance[i] as f64 / steps as f64,
            slip[i] / (stance[i].max(1) as f64 * dt)
        );
        println!(
            "      material-point slip speed at the loaded contact {:.4} m/s",
            material_slip[i] / (material_n[i].max(1) as f64 * dt)
        );
    }
    println!(
        "friction usage |Ft|/Fn of loaded feet: {:.3} when the foot then slid (n {}), {:.3} when it stuck (n {})",
        ratio_slid.0 / ratio_slid.1.max(1) as f64,
        ratio_slid.1,
        ratio_stuck.0 / ratio_stuck.1.max(1) as f64,
        ratio_stuck.1
    );
    for (name, b) in ["front", "hind"].iter().zip(&bins) {
        let share: Vec<String> = b
            .iter()
            .map(|(n, c, _)| format!("{:3.0}", 100.0 * *c as f64 / *n as f64))
            .collect();
        let force: Vec<String> = b
            .iter()
            .map(|(_, c, f)| format!("{:4.2}", f / (*c).max(1) as f64))
            .collect();
        println!(
            "  {name} contact % by phase (swing 0-7 | stance 8-15): {}",
            share.join(" ")
        );
        println!(
            "  {name} mean Fn (N) by phase:                       {}",
            force.join(" ")
        );
    }
    println!(
        "servo tracking RMS {:.4} rad; mean pitch {:.2} deg; max penetration {:.2} mm",
        (track_sq / (8 * steps) as f64).sqrt(),
        (pitch_sum / steps as f64).to_degrees(),
        max_pen * 1e3
    );
    Ok(())
}

fn prev_world(
    w: &[Option<rat_rapier::rapier::math::Vector>; 4],
    i: usize,
) -> rat_rapier::rapier::math::Vector {
    w[i].expect("set together with the anchor")
}

fn foot_colliders(b: &RapierBackend) -> [rat_rapier::rapier::prelude::ColliderHandle; 4] {
    b.foot_colliders()
}
