//! Gait diagnostics of the open-loop trot (a = 1, 200 RL steps) on one terrain: which geoms touch
//! the terrain and how hard, foot contact by gait phase, foot slip and friction usage, servo
//! tracking, trunk pitch.
//!
//! ```text
//! cargo run --release -p rat-rapier --example diagnose -- [terrain] [--robot robot.toml] [--env env.toml]
//!     [--law mujoco|be] [--fbias 0|1] [--pgs N] [--substeps N] [--hz F] [--zeta Z]
//! ```
// Rapier's scalar is f64 in the default build, so its `as f64` casts are no-ops there.
#![allow(clippy::unnecessary_cast)]
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use rat_rapier::rapier::math::Vector;
use rat_rapier::{RapierBackend, RapierSettings, ServoLaw};
use std::collections::BTreeMap;

/// Slip of one foot: the material point of the foot at its loaded contact, followed for a step.
#[derive(Default)]
struct Slip {
    /// The loaded contact point in the foot collider's frame, and where it was in the world.
    anchor: Option<(Vector, Vector)>,
    /// `|F_t| / F_n` of the foot's contact in the last step.
    usage: Option<f64>,
    /// Sum of slip distances (m) and their count.
    total: f64,
    n: u64,
}

const SLIDING_MPS: f64 = 0.02;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut terrain = "flat".to_string();
    let mut robot = RobotSpec::shipped();
    let mut spec = EnvSpec::shipped();
    let mut s = RapierSettings::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--robot" => robot = RobotSpec::load(val()?)?,
            "--env" => spec = EnvSpec::load(val()?)?,
            "--law" => {
                s.servo_law = match val()?.as_str() {
                    "be" => ServoLaw::BackwardEuler,
                    _ => ServoLaw::MujocoImplicitFast,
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
    let scene = CompiledScene::new(
        Scene {
            robot,
            terrain: TerrainSpec::named(&terrain)?,
        },
        spec.clone(),
    )?;
    let env = Env::new(RapierBackend::with_settings(&scene, s)?, &scene);
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let cycle = u64::from(env.cluster().steps_per_cycle());
    let weight = env.model().total_mass_kg() * env.model().gravity_mps2;
    let steps = u64::from(spec.episode.max_rl_steps) * u64::from(env.cluster().n_step());
    let mut b = env.into_backend();
    b.reset(&init)?;
    b.set_joint_targets(&init.joint_targets);
    for _ in 0..spec.episode.settle_steps {
        b.step()?;
    }
    println!(
        "after settling: IMU at {:.4?}, foot forces {:.3?} N (weight {weight:.3} N)",
        b.sensors()?.imu_position_world,
        b.foot_normal_forces()
    );
    let dt = b.model().scene().timestep_s();
    let feet = b.foot_colliders();
    let mut touch: BTreeMap<String, (u64, f64)> = BTreeMap::new();
    let mut stance = [0u64; 4];
    let mut slip: [Slip; 4] = Default::default();
    // Friction usage of loaded feet, split by whether the foot slid in the next step.
    let (mut usage_sliding, mut usage_sticking) = ((0.0, 0u64), (0.0, 0u64));
    // Per front / hind: (samples, in contact, normal force sum) in 16 phase bins (swing 0-7).
    let mut bins = [[(0u64, 0u64, 0.0f64); 16]; 2];
    let (mut track_sq, mut pitch_sum, mut max_pen) = (0.0, 0.0, 0.0f64);
    let mut ran = 0;
    for k in 0..steps {
        let m = mapper.map(k, [1.0; 4])?;
        b.set_joint_targets(&m.targets);
        if let Err(e) = b.step() {
            println!("step {k}: {e}");
            break;
        }
        ran += 1;
        let f = b.sensors()?;
        for c in b.contacts() {
            let e = touch
                .entry(format!("{} on {}", c.robot_geom, c.terrain))
                .or_default();
            e.0 += 1;
            e.1 += c.normal_force_n;
        }
        max_pen = max_pen.max(b.max_penetration_m());
        let forces = b.foot_normal_forces();
        for (i, phi) in spec.gait.phase_offsets.iter().enumerate() {
            let phase = ((k % cycle) as f64 / cycle as f64 + phi).fract();
            let bin = &mut bins[i / 2][(phase * 16.0) as usize];
            bin.0 += 1;
            if forces[i] > 0.0 {
                stance[i] += 1;
                bin.1 += 1;
                bin.2 += forces[i];
            }
        }
        let w = b.world();
        for (i, foot) in feet.iter().enumerate() {
            let pose = *w.colliders[*foot].position();
            let sl = &mut slip[i];
            if let Some((local, was)) = sl.anchor {
                let d = pose * local - was;
                let dist = ((d.x * d.x + d.y * d.y) as f64).sqrt();
                sl.total += dist;
                sl.n += 1;
                if let Some(u) = sl.usage {
                    let acc = if dist / dt > SLIDING_MPS {
                        &mut usage_sliding
                    } else {
                        &mut usage_sticking
                    };
                    acc.0 += u;
                    acc.1 += 1;
                }
            }
            sl.anchor = None;
            let (mut fn_imp, mut ft_imp) = (0.0f64, 0.0f64);
            for pair in w.narrow_phase.contact_pairs_with(*foot) {
                for mf in pair.solver_manifolds() {
                    for pt in &mf.points {
                        fn_imp += pt.data.impulse as f64;
                        ft_imp += pt.data.tangent_impulse.x.hypot(pt.data.tangent_impulse.y) as f64;
                    }
                }
                for mf in pair.manifolds() {
                    for pt in mf.points.iter().filter(|p| p.data.impulse > 0.0) {
                        let local = if pair.collider1 == *foot {
                            pt.local_p1
                        } else {
                            pt.local_p2
                        };
                        sl.anchor = Some((local, pose * local));
                    }
                }
            }
            sl.usage = (fn_imp > 0.0).then(|| ft_imp / fn_imp);
        }
        for (q, t) in f.joint_positions.iter().zip(&m.targets) {
            track_sq += (q - t).powi(2);
        }
        pitch_sum += f.orientation.euler_angles().1;
    }
    let n = ran.max(1) as f64;
    println!(
        "terrain {terrain}: final IMU {:.3?}",
        b.sensors()?.imu_position_world
    );
    println!("contacts (share of steps, mean normal force while touching):");
    for (k, (c, fz)) in &touch {
        println!(
            "  {k:28} {:6.1} %  {:.3} N",
            100.0 * *c as f64 / n,
            fz / *c as f64
        );
    }
    for (i, leg) in ["LF", "RF", "LH", "RH"].iter().enumerate() {
        println!(
            "  {leg}: duty factor {:.2}, slip speed of the loaded contact point {:.4} m/s",
            stance[i] as f64 / n,
            slip[i].total / (slip[i].n.max(1) as f64 * dt)
        );
    }
    println!(
        "friction usage |Ft|/Fn of loaded feet: {:.3} when the foot then slid (n {}), {:.3} when it stuck (n {})",
        usage_sliding.0 / usage_sliding.1.max(1) as f64,
        usage_sliding.1,
        usage_sticking.0 / usage_sticking.1.max(1) as f64,
        usage_sticking.1
    );
    for (name, b) in ["front", "hind"].iter().zip(&bins) {
        let share: Vec<String> = b
            .iter()
            .map(|(s, c, _)| format!("{:3.0}", 100.0 * *c as f64 / (*s).max(1) as f64))
            .collect();
        let force: Vec<String> = b
            .iter()
            .map(|(_, c, fz)| format!("{:4.2}", fz / (*c).max(1) as f64))
            .collect();
        println!(
            "  {name:5} contact % by phase (swing 0-7 | stance 8-15): {}",
            share.join(" ")
        );
        println!(
            "  {name:5} mean Fn (N) by phase:                        {}",
            force.join(" ")
        );
    }
    println!(
        "servo tracking RMS {:.4} rad; mean pitch {:.2} deg (negative: nose up); max penetration {:.2} mm",
        (track_sq / (8.0 * n)).sqrt(),
        (pitch_sum / n).to_degrees(),
        max_pen * 1e3
    );
    Ok(())
}
