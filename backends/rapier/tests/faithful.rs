//! The faithful twin (`models/robot/rat-faithful.toml`) in Rapier: the emulated tendon acting in
//! the engine, the passive springs' free response, the start pose, determinism, and the open-loop
//! trot's figures from noisy starts against the authors' own model
//! (`models/reference/authors-open-loop.json`), with `rat_eval::open_loop`'s definitions and the
//! MuJoCo test's tolerances.
//! CI runs a 3-start subset; the full 10-start set is the `faithful_reference` example
//! (`cargo run --release -p rat-rapier --example faithful_reference`), whose output is committed in
//! `models/reference/faithful-rapier.txt`.
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::model::RobotModel;
use rat_core::scene::CompiledScene;
use rat_core::spec::{RobotSpec, Scene, TerrainSpec};
use rat_core::tendon::LimitPenalty;
use rat_eval::open_loop::targets::flat_misses;
use rat_eval::open_loop::{
    AuthorsReference, OpenLoopEpisode, OpenLoopStatus, OpenLoopSummary, Twin, episodes_on,
    reference_scene,
};
use rat_rapier::{RapierBackend, RapierModel, RapierSettings};
use std::sync::Arc;

/// Starts of the CI subset.
const CI_STARTS: u64 = 3;

/// The faithful twin on flat ground without gravity, edited by `edit`, on a fixed stand, reset to
/// its start pose holding the stand command.
fn on_stand(edit: impl FnOnce(&mut RobotSpec)) -> (CompiledScene, RapierBackend) {
    let mut scene = Scene {
        robot: RobotSpec::faithful(),
        terrain: TerrainSpec::named("flat").unwrap(),
    };
    scene.robot.simulation.gravity_mps2 = 0.0;
    edit(&mut scene.robot);
    let scene = CompiledScene::new(scene, rat_core::spec::EnvSpec::faithful()).unwrap();
    let settings = RapierSettings {
        fixed_trunk: true,
        ..RapierSettings::default()
    };
    let env = Env::new(
        RapierBackend::with_settings(&scene, settings).unwrap(),
        &scene,
    );
    let mut init = env.initial_state(0);
    init.body_position_m.z += 0.05;
    let mut b = env.into_backend();
    b.reset(&init).unwrap();
    b.set_joint_targets(&scene.stand());
    (scene, b)
}

/// Inertia (kg m^2) of body `b` about the `+y` axis through its frame origin, plus `armature`.
fn about_axis(model: &RobotModel, b: usize, armature: f64) -> f64 {
    let body = &model.bodies[b];
    let c = body.com;
    armature + body.inertia[(1, 1)] + body.mass_kg * (c.x * c.x + c.z * c.z)
}

/// The front ankle's spring (damping removed) swings about its rest with the analytic period
/// `2 pi sqrt(I_eff / k)`, `I_eff` the armature plus the foot's inertia about the ankle axis,
/// within 1 %, and keeps its amplitude within 2 % over 5 periods.
#[test]
fn a_passive_spring_swings_about_its_rest_with_the_analytic_period() {
    let (scene, mut b) = on_stand(|r| {
        r.faithful.as_mut().unwrap().front.ankle.damping_nms_per_rad = 0.0;
    });
    let m = scene.model();
    let p = 1; // LF ankle
    let pj = &m.passive_joints[p];
    let amplitude = 0.3;
    b.set_passive_angle(p, pj.rest_rad + amplitude).unwrap();
    let dt = scene.timestep_s();
    let mut samples = vec![];
    for _ in 0..1000 {
        b.step().unwrap();
        samples.push(b.passive_angle(p).unwrap() - pj.rest_rad);
    }
    let crossings: Vec<f64> = samples
        .windows(2)
        .enumerate()
        .filter(|(_, w)| w[0] > 0.0 && w[1] <= 0.0)
        .map(|(k, w)| (k as f64 + 1.0 + w[0] / (w[0] - w[1])) * dt)
        .collect();
    assert!(crossings.len() >= 5, "{crossings:?}");
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let i_eff = about_axis(m, pj.child, pj.armature);
    let analytic = 2.0 * std::f64::consts::PI * (i_eff / pj.stiffness).sqrt();
    assert!(
        (period / analytic - 1.0).abs() < 0.01,
        "period {period} s, analytic {analytic} s"
    );
    let peak = samples[samples.len() - 200..]
        .iter()
        .fold(0.0f64, |a, x| a.max(x.abs()));
    assert!(
        (peak / amplitude - 1.0).abs() < 0.02,
        "amplitude {peak} rad after 5 periods, started at {amplitude} rad"
    );
}

/// With the tendon slack, the front knee returns to its spring's rest angle with its own damping.
#[test]
fn a_displaced_knee_returns_to_rest() {
    let (scene, mut b) = on_stand(|_| {});
    let m = scene.model();
    let t = &m.tendons[0];
    let p = t.knee_joint;
    let pj = &m.passive_joints[p];
    let mut targets = scene.stand();
    // Front reel: dL/dm2 < 0, the largest command pays out the most tendon.
    assert!(t.closed_form.reel_moment_arm_m < 0.0);
    targets[t.reel_joint] = m.command_range_rad.1;
    b.set_joint_targets(&targets);
    let from = pj.rest_rad - 0.3;
    for k in 0..=30 {
        let th = from + 0.3 * k as f64 / 30.0;
        let l = t.closed_form.length_m(targets[t.reel_joint], th);
        assert!(l < t.length_max_m, "tendon taut at {th} rad: {l} m");
    }
    for _ in 0..200 {
        b.step().unwrap();
    }
    b.set_passive_angle(p, from).unwrap();
    for _ in 0..1000 {
        b.step().unwrap();
    }
    let q = b.passive_angle(p).unwrap();
    assert!(
        (q - pj.rest_rad).abs() < 1e-3,
        "knee at {q} rad, rest {} rad",
        pj.rest_rad
    );
}

/// A reel wound 5 mm past the tendon's limit bends the knee against its spring; at rest the knee's
/// spring torque balances the penalty's torque of the closed-form stretch (computed here from
/// `LimitPenalty` with the armature-plus-link inertias) within 2 %: the emulated tendon acts in
/// the engine with the closed form's moment arm and sign.
#[test]
fn the_emulated_tendon_balances_the_knee_spring() {
    for leg in 0..4 {
        let (scene, mut b) = on_stand(|_| {});
        let m = scene.model();
        let t = &m.tendons[leg];
        let pj = &m.passive_joints[t.knee_joint];
        let reel = &m.joints[t.reel_joint];
        let mut targets = scene.stand();
        // Wind the reel until the route at the knee's rest is 5 mm longer than the tendon.
        let c = &t.closed_form;
        let m2 = (t.length_max_m + 0.005 - c.reel_length_at_zero_m - c.hip_pickup_m(pj.rest_rad))
            / c.reel_moment_arm_m;
        assert!(m2.abs() < 1.5, "{m2}");
        targets[t.reel_joint] = m2;
        b.set_joint_targets(&targets);
        for _ in 0..3000 {
            b.step().unwrap();
        }
        let m2 = b.sensors().unwrap().joint_positions[t.reel_joint];
        let th = b.passive_angle(t.knee_joint).unwrap();
        assert!(b.passive_velocity(t.knee_joint).unwrap().abs() < 1e-6);
        let x = t.closed_form.length_m(m2, th) - t.length_max_m;
        assert!(x > 0.0 && x < 0.003, "{}: stretch {x} m", t.name);
        let arms = t.closed_form.moment_arms_m(th);
        let m_eff = LimitPenalty::effective_mass_kg(
            arms,
            about_axis(m, reel.child, reel.armature),
            about_axis(m, pj.child, pj.armature),
        );
        let penalty = LimitPenalty::new(&t.limit_softness);
        let (_, tau) = LimitPenalty::torques_nm(penalty.tension_n(x, 0.0, m_eff), arms);
        let spring = -pj.stiffness * (th - pj.rest_rad);
        assert!(
            (th - pj.rest_rad).abs() > 0.05,
            "{}: the knee did not move",
            t.name
        );
        assert!(
            (tau + spring).abs() < 0.02 * spring.abs(),
            "{}: tendon {tau} N m, spring {spring} N m at {th} rad",
            t.name
        );
    }
}

#[test]
fn the_start_pose_is_inside_every_limit_and_applied_on_reset() {
    let scene = reference_scene(Twin::Faithful, "flat").unwrap();
    let m = scene.model();
    for t in &m.tendons {
        let knee = &m.passive_joints[t.knee_joint];
        let l = t
            .closed_form
            .length_m(scene.stand()[t.reel_joint], knee.start_rad);
        assert!(
            l < t.length_max_m,
            "{}: {l} m, max {}",
            t.name,
            t.length_max_m
        );
    }
    let mut env = Env::new(RapierBackend::new(&scene).unwrap(), &scene);
    for seed in 0..3 {
        let init = env.initial_state(seed);
        let b = env.backend_mut();
        b.reset(&init).unwrap();
        for (k, p) in m.passive_joints.iter().enumerate() {
            assert!(p.range_rad.0 < p.start_rad && p.start_rad < p.range_rad.1);
            assert!((b.passive_angle(k).unwrap() - p.start_rad).abs() < 1e-12);
        }
        let q = b.sensors().unwrap().joint_positions;
        for (j, jm) in m.joints.iter().enumerate() {
            assert!((q[j] - init.joint_angles[j]).abs() < 1e-12, "{}", jm.name);
        }
        b.set_joint_targets(&scene.stand());
        for _ in 0..scene.env().episode.settle_steps {
            b.step().unwrap();
        }
        // Standing: every passive joint inside its range (Rapier's limits are soft: 1 mrad), every
        // tendon within 1 mm of its limit.
        let q = b.sensors().unwrap().joint_positions;
        for (k, p) in m.passive_joints.iter().enumerate() {
            let a = b.passive_angle(k).unwrap();
            assert!(
                a > p.range_rad.0 - 1e-3 && a < p.range_rad.1 + 1e-3,
                "{} at {a}",
                p.name
            );
        }
        for t in &m.tendons {
            let x = t
                .closed_form
                .length_m(q[t.reel_joint], b.passive_angle(t.knee_joint).unwrap())
                - t.length_max_m;
            assert!(x < 0.001, "{}: {x} m past its limit standing", t.name);
        }
    }
}

/// Two runs of the same seed are bit-identical: sensors, passive joints and body poses over a
/// settle and 20 clusters of the trot.
#[test]
fn the_same_seed_twice_is_bit_identical() {
    let scene = reference_scene(Twin::Faithful, "planks").unwrap();
    let run = || {
        let mut env = Env::new(RapierBackend::new(&scene).unwrap(), &scene);
        let init = env.initial_state(7);
        let mapper = scene.mapper().clone();
        let model = scene.model().clone();
        let b = env.backend_mut();
        b.reset(&init).unwrap();
        b.set_joint_targets(&scene.stand());
        let mut out: Vec<u64> = vec![];
        let mut poses = vec![];
        for k in 0..(500 + 20 * scene.cluster().n_step() as u64) {
            if k >= 500 {
                b.set_joint_targets(&mapper.map(k - 500, [1.0; 4]).unwrap().targets);
            }
            b.step().unwrap();
            let f = b.sensors().unwrap();
            out.extend(f.joint_positions.iter().map(|v| v.to_bits()));
            out.extend(f.joint_torques.iter().map(|v| v.to_bits()));
            out.extend(f.imu_position_world.iter().map(|v| v.to_bits()));
            out.extend((0..8).map(|p| b.passive_angle(p).unwrap().to_bits()));
            b.body_poses(&model, &mut poses).unwrap();
            out.extend(
                poses
                    .iter()
                    .flat_map(|p| p.translation.vector.iter().map(|v| v.to_bits())),
            );
        }
        out
    };
    let (a, c) = (run(), run());
    assert_eq!(a.len(), c.len());
    assert!(a == c, "two runs of seed 7 differ");
}

/// `starts` open-loop episodes of 200 clusters on `terrain` and their summary.
fn episodes(terrain: &str, starts: u64) -> (Vec<OpenLoopEpisode>, OpenLoopSummary) {
    let scene = reference_scene(Twin::Faithful, terrain).unwrap();
    let model = Arc::new(RapierModel::new(&scene, RapierSettings::default()).unwrap());
    let eps = episodes_on(&scene, starts, 200, || {
        Ok::<_, rat_eval::EvalError>(RapierBackend::from_model(model.clone()))
    })
    .unwrap();
    let summary = OpenLoopSummary::of(terrain, &eps).unwrap();
    eprintln!("{}", summary.describe());
    (eps, summary)
}

#[test]
fn flat_trot_matches_the_authors_model() {
    let (_, s) = episodes("flat", CI_STARTS);
    let r = AuthorsReference::shipped().unwrap();
    let misses = flat_misses(&s, r.terrain("flat").unwrap());
    assert!(misses.is_empty(), "{}\n{}", s.describe(), misses.join("\n"));
}

#[test]
fn planks_and_stairs_stop_the_trot_standing() {
    for terrain in ["planks", "stairs"] {
        let (_, s) = episodes(terrain, CI_STARTS);
        assert_eq!(s.stuck, s.starts, "{}", s.describe());
    }
}

/// Uphill is climbed. On the logs Rapier departs from the authors' model: from 10 starts it passes
/// 5 and the stuck ones stop from 0.78 m on (`models/reference/faithful-rapier.txt`; the cause,
/// measured, is the contact softness mapping: the crate's README); what holds is that no start
/// falls and every start gets at least as far as the authors' nearest (0.47 m).
#[test]
fn uphill_is_climbed_and_logs_are_not_fallen() {
    let (_, s) = episodes("uphill", CI_STARTS);
    assert_eq!(s.passed, s.starts, "{}", s.describe());
    let (eps, s) = episodes("logs", CI_STARTS);
    for e in &eps {
        assert_ne!(e.status, OpenLoopStatus::Fallen, "{}", s.describe());
        assert!(e.distance_m >= 0.47, "{}", s.describe());
    }
}
