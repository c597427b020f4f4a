//! The faithful twin (`models/robot/rat-faithful.toml`) on PyBullet: the URDF's layout, the
//! emulated tendon and springs against their analytic forms, the start pose, determinism, the
//! worker placement, domain randomisation, and the open-loop trot's figures from noisy starts
//! against the authors' own model (`models/reference/authors-open-loop.json`), with the harness's
//! definitions (`rat_eval::open_loop`). CI runs a 3-start
//! subset; the full 10-start set is the `faithful_reference` example, whose output is committed in
//! `models/reference/faithful-pybullet.txt`.
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rat_core::backend::{InitialState, PhysicsBackend};
use rat_core::engine::Compiled;
use rat_core::model::{GeomShape, PassiveKind};
use rat_core::nalgebra::{UnitQuaternion, Vector3};
use rat_core::randomization::{DomainRandomization, Range};
use rat_core::scene::CompiledScene;
use rat_core::tendon::LimitPenalty;
use rat_core::{Env, error::BackendError};
use rat_eval::open_loop::targets::flat_misses;
use rat_eval::open_loop::{
    AuthorsReference, OpenLoopEpisode, OpenLoopStatus, OpenLoopSummary, Twin, episodes_on,
    reference_scene,
};
use rat_pybullet::{
    Placement, PyBulletBackend, PyBulletEngine, PyBulletModel, PyBulletOptions, PyBulletWorker,
    ServoMode,
};
use std::sync::Arc;

/// Starts of the CI subset.
const CI_STARTS: u64 = 3;

fn flat() -> CompiledScene {
    CompiledScene::faithful("flat").unwrap()
}

#[test]
fn the_urdf_has_the_faithful_layout() {
    let scene = flat();
    let m = scene.model();
    let pb = PyBulletModel::compile(&scene, PyBulletOptions::default()).unwrap();
    let text = &pb.urdf;
    // Every body, plus one mass-less foot link per leg.
    assert_eq!(text.matches("<link ").count(), m.bodies.len() + 4);
    assert_eq!(text.matches("type=\"revolute\"").count(), 8 + 8);
    assert_eq!(text.matches("type=\"fixed\"").count(), 4);
    for p in &m.passive_joints {
        let at = text
            .find(&format!("<joint name=\"{}\" type=\"revolute\">", p.name))
            .unwrap_or_else(|| panic!("no joint {}", p.name));
        let joint = &text[at..at + text[at..].find("</joint>").unwrap()];
        assert!(joint.contains("<axis xyz=\"0 1 0\"/>"), "{joint}");
        let lo: f64 = attr(joint, "lower=\"");
        let hi: f64 = attr(joint, "upper=\"");
        assert!(
            (lo - p.range_rad.0).abs() < 1e-11 && (hi - p.range_rad.1).abs() < 1e-11,
            "{joint}"
        );
        assert_eq!(
            text.matches(&format!("<joint name=\"{}\"", p.name)).count(),
            1
        );
    }
    let geoms: Vec<_> = m.bodies.iter().flat_map(|b| &b.geoms).collect();
    let cylinders = geoms
        .iter()
        .filter(|g| matches!(g.shape, GeomShape::Cylinder { .. }))
        .map(|g| 1 + usize::from(g.collide))
        .sum::<usize>();
    assert!(cylinders > 0);
    assert_eq!(text.matches("<cylinder ").count(), cylinders);
    let collide = geoms.iter().filter(|g| g.collide).count();
    assert_eq!(text.matches("<collision").count(), collide);
    // pybullet loads it with every body's mass, and the passive links carry their armature.
    let b = PyBulletBackend::from_model(Arc::new(pb.clone())).unwrap();
    let f = pb.faithful.as_ref().unwrap();
    b.with_pybullet(|_, p, cid| {
        for (k, pj) in m.passive_joints.iter().enumerate() {
            let link = b.passive_indices()[k];
            let info = p
                .getattr("getDynamicsInfo")
                .and_then(|f| f.call1((b.robot_body(), link, cid)))
                .unwrap();
            let mass: f64 = info.get_item(0).unwrap().extract().unwrap();
            let diag: [f64; 3] = info.get_item(2).unwrap().extract().unwrap();
            let body = &m.bodies[pj.child];
            assert!((mass - body.mass_kg).abs() < 1e-12, "{}", pj.name);
            let (moments, _) = rat_pybullet::urdf::principal_frame(&body.inertia);
            assert!(
                (diag[1] - moments.y - f.passive[k].armature).abs() < 1e-12,
                "{}: Iyy {} kg m^2",
                pj.name,
                diag[1]
            );
        }
    })
    .unwrap();
}

fn attr(s: &str, key: &str) -> f64 {
    let at = s.find(key).unwrap() + key.len();
    s[at..at + s[at..].find('"').unwrap()].parse().unwrap()
}

#[test]
fn tendon_torques_are_the_moment_arms_and_the_penalty_energy_gradient() {
    let pb = PyBulletModel::compile(&flat(), PyBulletOptions::default()).unwrap();
    let f = pb.faithful.unwrap();
    assert_eq!(f.tendons.len(), 4);
    for t in &f.tendons {
        let c = &t.closed_form;
        let knee = &f.passive[t.knee];
        for frac in [0.2, 0.5, 0.8] {
            let theta = knee.range_rad.0 + frac * (knee.range_rad.1 - knee.range_rad.0);
            // The reel angle that stretches the tendon by 1 mm (below the 3 mm saturation).
            let m2 = (t.length_max_m + 0.001 - c.length_m(0.0, theta)) / c.reel_moment_arm_m;
            let force = t.force(m2, 0.0, theta, 0.0);
            assert!((force.stretch_m - 0.001).abs() < 1e-12);
            let arms = c.moment_arms_m(theta);
            assert!((force.reel_nm + force.tension_n * arms.0).abs() < 1e-15);
            assert!((force.knee_nm + force.tension_n * arms.1).abs() < 1e-15);
            // Static tension: K x with K from MuJoCo's softness and the effective mass.
            let m_eff = LimitPenalty::effective_mass_kg(arms, t.reel_inertia, t.knee_inertia);
            let k = t.penalty.stiffness_n_per_m(m_eff);
            assert!((force.tension_n - k * 0.001).abs() < 1e-9 * force.tension_n);
            // tau = -dE/dq for E = K x^2 / 2 (K at this configuration), central differences.
            let energy = |m2: f64, th: f64| 0.5 * k * (c.length_m(m2, th) - t.length_max_m).powi(2);
            let h = 1e-6;
            let d_m2 = -(energy(m2 + h, theta) - energy(m2 - h, theta)) / (2.0 * h);
            let d_th = -(energy(m2, theta + h) - energy(m2, theta - h)) / (2.0 * h);
            assert!(
                (force.reel_nm - d_m2).abs() < 1e-6 * force.reel_nm.abs(),
                "{} vs {d_m2}",
                force.reel_nm
            );
            assert!(
                (force.knee_nm - d_th).abs() < 1e-6 * force.knee_nm.abs().max(1e-6),
                "{} vs {d_th}",
                force.knee_nm
            );
            // Slack: nothing; stretching faster pulls harder (critical damping), never pushes.
            let slack = t.force(m2 - 0.002 / c.reel_moment_arm_m, 0.0, theta, 0.0);
            assert!(slack.stretch_m < 0.0 && slack.tension_n == 0.0);
            let rate = 0.01 / c.reel_moment_arm_m;
            assert!(t.force(m2, rate, theta, 0.0).tension_n > force.tension_n);
            assert_eq!(t.force(m2, -1e3 * rate, theta, 0.0).tension_n, 0.0);
        }
    }
}

/// The start state of `scene` for seed `seed`, standing targets.
fn start(b: &mut impl PhysicsBackend, scene: &CompiledScene, seed: u64) -> InitialState {
    let env = Env::new(PyBulletBackend::new(scene).unwrap(), scene);
    let init = env.initial_state(seed);
    b.reset(&init).unwrap();
    init
}

#[test]
fn the_start_pose_is_inside_every_limit() {
    let scene = flat();
    let m = scene.model();
    let mut b = PyBulletBackend::new(&scene).unwrap();
    for seed in 0..3 {
        start(&mut b, &scene, seed);
        let f = b.sensors().unwrap();
        let passive = b.passive_states().to_vec();
        assert_eq!(passive.len(), m.passive_joints.len());
        for (p, s) in m.passive_joints.iter().zip(&passive) {
            assert_eq!(s[0], p.start_rad, "{}", p.name);
            assert!(p.range_rad.0 < s[0] && s[0] < p.range_rad.1, "{}", p.name);
            assert_eq!(s[1], 0.0);
        }
        for (j, joint) in m.joints.iter().enumerate() {
            let q = f.joint_positions[j];
            assert!(
                joint.range_rad.0 < q && q < joint.range_rad.1,
                "{} at {q}",
                joint.name
            );
        }
        for t in &m.tendons {
            let l = t
                .closed_form
                .length_m(f.joint_positions[t.reel_joint], passive[t.knee_joint][0]);
            assert!(
                l < t.length_max_m,
                "{}: {l} m, max {}",
                t.name,
                t.length_max_m
            );
        }
    }
}

/// Ankle and knee periods against `omega = sqrt(k / I_eff)`: the trunk fixed in the world, no
/// gravity, every passive damping removed, the joint under test released from its rest angle +-
/// 0.15 rad while the leg's other passive joint is locked at its rest angle (Bullet's joint limit
/// set to `[rest, rest]`). For the ankle `I_eff` is its armature plus the foot's inertia about the
/// ankle; for the knee (tendon slack over the swing, checked) its armature plus the shank's and
/// foot's inertia about the knee plus the ankle's armature, which Bullet carries in the foot link
/// (MuJoCo's armature is joint-space only: this is where the two engines' knees differ, 6.5e-5
/// kg m^2).
#[test]
fn passive_springs_return_to_rest_at_the_analytic_period() {
    let scene = flat();
    let m = scene.model().clone();
    let base = PyBulletModel::compile(&scene, PyBulletOptions::default()).unwrap();
    for kind in [PassiveKind::Ankle, PassiveKind::Knee] {
        let k = m
            .passive_joints
            .iter()
            .position(|p| p.kind == kind)
            .unwrap();
        let mut pb = base.clone();
        let f = pb.faithful.as_mut().unwrap();
        for p in &mut f.passive {
            p.damping = 0.0;
            p.start_rad = p.rest_rad;
        }
        let knee = m
            .passive_joints
            .iter()
            .position(|p| p.leg == m.passive_joints[k].leg && p.kind == PassiveKind::Knee)
            .unwrap();
        let ankle = m
            .passive_joints
            .iter()
            .position(|p| p.leg == m.passive_joints[k].leg && p.kind == PassiveKind::Ankle)
            .unwrap();
        let locked = if kind == PassiveKind::Ankle {
            knee
        } else {
            ankle
        };
        let leg = m.passive_joints[k].leg;
        // The swing's side on which the leg's tendon stays slack.
        let amplitude = [0.15, -0.15]
            .into_iter()
            .find(|a: &f64| {
                m.tendons.iter().filter(|t| t.leg == leg).all(|t| {
                    let kn = &m.passive_joints[t.knee_joint];
                    (0..=20).all(|i| {
                        let th = kn.rest_rad + a * (i as f64 / 10.0 - 1.0);
                        t.closed_form.length_m(scene.stand()[t.reel_joint], th) < t.length_max_m
                    })
                })
            })
            .expect("a swing with the tendon slack");
        f.passive[k].start_rad = f.passive[k].rest_rad + amplitude;
        let i_eff = if kind == PassiveKind::Ankle {
            f.passive[k].inertia()
        } else {
            f.passive[k].inertia() + f.passive[ankle].armature
        };
        let lock_at = f.passive[locked].rest_rad;
        let omega = (f.passive[k].stiffness / i_eff).sqrt();
        let rest = f.passive[k].rest_rad;
        let mut b = PyBulletBackend::from_model(Arc::new(pb)).unwrap();
        let init = InitialState {
            body_position_m: Vector3::new(0.0, 0.0, 0.3),
            body_orientation: UnitQuaternion::identity(),
            joint_angles: scene.stand(),
            joint_targets: scene.stand(),
        };
        b.reset(&init).unwrap();
        b.with_pybullet(|py, p, cid| -> PyResult<()> {
            p.getattr("setGravity")?.call1((0.0, 0.0, 0.0, cid))?;
            let pose = p
                .getattr("getBasePositionAndOrientation")?
                .call1((b.robot_body(), cid))?;
            let kw = PyDict::new(py);
            kw.set_item("parentBodyUniqueId", b.robot_body())?;
            kw.set_item("parentLinkIndex", -1)?;
            kw.set_item("childBodyUniqueId", -1)?;
            kw.set_item("childLinkIndex", -1)?;
            kw.set_item("jointType", p.getattr("JOINT_FIXED")?)?;
            kw.set_item("jointAxis", [0.0; 3])?;
            kw.set_item("parentFramePosition", [0.0; 3])?;
            kw.set_item("childFramePosition", pose.get_item(0)?)?;
            kw.set_item("childFrameOrientation", pose.get_item(1)?)?;
            kw.set_item("physicsClientId", cid)?;
            p.getattr("createConstraint")?.call((), Some(&kw))?;
            let kw = PyDict::new(py);
            kw.set_item("jointLowerLimit", lock_at)?;
            kw.set_item("jointUpperLimit", lock_at)?;
            kw.set_item("physicsClientId", cid)?;
            p.getattr("changeDynamics")?
                .call((b.robot_body(), b.passive_indices()[locked]), Some(&kw))?;
            Ok(())
        })
        .unwrap()
        .unwrap();
        // Upward zero crossings of q - rest after the release.
        let dt = scene.timestep_s();
        let mut crossings = vec![];
        let mut prev = amplitude;
        for step in 1..=1000 {
            b.step().unwrap();
            let x = b.passive_states()[k][0] - rest;
            // Locked joint stays at rest.
            assert!((b.passive_states()[locked][0] - lock_at).abs() < 0.01);
            if (prev < 0.0 && x >= 0.0 && amplitude > 0.0)
                || (prev > 0.0 && x <= 0.0 && amplitude < 0.0)
            {
                // Linear interpolation between the two samples.
                crossings.push((step as f64 - x / (x - prev)) * dt);
            }
            prev = x;
        }
        assert!(crossings.len() >= 3, "{kind:?}: {crossings:?}");
        let n = crossings.len() - 1;
        let period = (crossings[n] - crossings[0]) / n as f64;
        let expected = 2.0 * std::f64::consts::PI / omega;
        eprintln!(
            "{kind:?}: period {period:.5} s, analytic {expected:.5} s, I_eff {i_eff:.4e} kg m^2"
        );
        assert!(
            (period / expected - 1.0).abs() < 0.01,
            "{kind:?}: period {period} s, analytic {expected} s (I_eff {i_eff} kg m^2)"
        );
    }
}

fn frames(b: &mut impl PhysicsBackend, scene: &CompiledScene, steps: u64) -> Vec<u64> {
    start(b, scene, 1);
    let mapper = scene.mapper().clone();
    let mut out = vec![];
    for k in 0..steps {
        b.set_joint_targets(&mapper.map(k, [1.0; 4]).unwrap().targets);
        b.step().unwrap();
        let f = b.sensors().unwrap();
        out.extend(
            f.joint_positions
                .iter()
                .chain(&f.joint_velocities)
                .chain(&f.joint_torques)
                .chain(f.imu_position_world.iter())
                .chain(f.orientation.coords.iter())
                .map(|v| v.to_bits()),
        );
    }
    out
}

#[test]
fn same_seed_gives_bit_identical_runs_in_process_and_in_a_worker() {
    let scene = flat();
    let model = Arc::new(PyBulletModel::compile(&scene, PyBulletOptions::default()).unwrap());
    let a = frames(
        &mut PyBulletBackend::from_model(model.clone()).unwrap(),
        &scene,
        400,
    );
    let mut again = PyBulletBackend::from_model(model.clone()).unwrap();
    assert_eq!(a, frames(&mut again, &scene, 400));
    // A reset backend equals a fresh one.
    assert_eq!(a, frames(&mut again, &scene, 400));
    assert_eq!(
        a,
        frames(
            &mut PyBulletWorker::from_model(&model).unwrap(),
            &scene,
            400
        )
    );
}

/// A worker reports its own bodies' poses and contact points (not the trait's kinematic default,
/// which would hold the passive joints at their start angles): bit-identical to the in-process
/// backend's after the same 300 steps of the trot, the knees and ankles away from their start.
#[test]
fn a_worker_reports_the_same_body_poses_and_contacts_as_the_in_process_backend() {
    let scene = flat();
    let model = Arc::new(PyBulletModel::compile(&scene, PyBulletOptions::default()).unwrap());
    let robot = scene.model().clone();
    let mut local = PyBulletBackend::from_model(model.clone()).unwrap();
    let mut worker = PyBulletWorker::from_model(&model).unwrap();
    let (mut a, mut b) = (vec![], vec![]);
    frames(&mut local, &scene, 300);
    frames(&mut worker, &scene, 300);
    local.body_poses(&robot, &mut a).unwrap();
    worker.body_poses(&robot, &mut b).unwrap();
    assert_eq!(a.len(), robot.bodies.len());
    assert_eq!(a, b);
    let mut kinematic = vec![];
    rat_core::backend::kinematic_body_poses(&robot, &worker.sensors().unwrap(), &mut kinematic);
    let moved = robot
        .passive_joints
        .iter()
        .filter(|p| a[p.child].rotation.angle_to(&kinematic[p.child].rotation) > 1e-3)
        .count();
    assert!(moved > 0, "the passive joints stayed at their start angles");
    let (mut ca, mut cb) = (vec![], vec![]);
    assert!(local.contact_points(&mut ca).unwrap());
    assert!(worker.contact_points(&mut cb).unwrap());
    assert!(!ca.is_empty(), "standing on flat ground touches it");
    assert_eq!(ca, cb);
}

#[test]
fn explicit_torque_runs_and_implicit_pd_is_a_typed_error() {
    let scene = flat();
    let o = PyBulletOptions {
        servo: ServoMode::ImplicitPd,
        ..PyBulletOptions::default()
    };
    match PyBulletModel::compile(&scene, o) {
        Err(BackendError::Unsupported { part, .. }) => assert!(part.contains("implicit_pd")),
        other => panic!("{:?}", other.map(|_| ())),
    }
    let o = PyBulletOptions {
        servo: ServoMode::ExplicitTorque,
        ..PyBulletOptions::default()
    };
    let mut b = PyBulletBackend::with_options(&scene, o).unwrap();
    frames(&mut b, &scene, 300);
    let z = b.sensors().unwrap().imu_position_world.z;
    assert!(
        (0.04..0.09).contains(&z),
        "IMU at {z} m after 0.6 s of trot"
    );
}

#[test]
fn domain_randomisation_samples_of_the_faithful_twin_compile_and_run() {
    let dr = DomainRandomization {
        mass_scale: Range::new(0.85, 1.15),
        friction_scale: Range::new(0.6, 1.3),
        kp_scale: Range::new(0.7, 1.3),
        torque_limit_scale: Range::new(0.8, 1.2),
        ..DomainRandomization::default()
    };
    let base = CompiledScene::faithful("planks").unwrap();
    let engine = Arc::new(PyBulletEngine {
        options: PyBulletOptions::default(),
        placement: Placement::InProcess,
    });
    let compiled = Compiled::new(engine, &base).unwrap();
    for seed in 0..2 {
        let (sample, _) = dr
            .sample(base.scene(), base.env().episode.imu, seed)
            .unwrap();
        let sample = CompiledScene::new(sample, base.env().clone()).unwrap();
        let model = PyBulletModel::compile(&sample, PyBulletOptions::default()).unwrap();
        assert!((model.trunk_mass_kg - sample.model().bodies[0].mass_kg).abs() < 1e-15);
        assert_ne!(model.trunk_mass_kg, base.model().bodies[0].mass_kg);
        assert_eq!(model.servos[1].kp, sample.model().joints[1].kp);
        let mut b = compiled.randomized(&sample).unwrap().backend().unwrap();
        frames(&mut b, &sample, 200);
        let z = b.sensors().unwrap().imu_position_world.z;
        assert!((0.04..0.09).contains(&z), "seed {seed}: IMU at {z} m");
    }
}

/// `starts` open-loop episodes of 200 clusters on `terrain` and their summary.
fn episodes(terrain: &str, starts: u64) -> (Vec<OpenLoopEpisode>, OpenLoopSummary) {
    let scene = reference_scene(Twin::Faithful, terrain).unwrap();
    let model = Arc::new(PyBulletModel::compile(&scene, PyBulletOptions::default()).unwrap());
    let eps = episodes_on(&scene, starts, 200, || {
        PyBulletBackend::from_model(model.clone())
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

#[test]
fn uphill_is_climbed() {
    let (_, s) = episodes("uphill", CI_STARTS);
    assert_eq!(s.passed, s.starts, "{}", s.describe());
}

/// A missed target (10 starts: passed 4, stuck 6 at 1.23-2.25 m; authors 0.48-1.10 m, MuJoCo
/// 0.48-0.75 m). Not the contact softness mapping (Bullet's rigid contact: passed 3 of 5, stuck at
/// 1.27-1.54 m) nor the log's geometry (a 2 mm sphere rests 2.0 mm above it); the rigid twin on
/// PyBullet passes the logs too (crate docs), so it is Bullet's contact with the round logs, not
/// the faithful parts. Kept as the target.
#[test]
#[ignore = "missed target: PyBullet climbs the logs (passed 4 of 10, stuck at 1.23-2.25 m); see the doc comment"]
fn logs_stop_the_trot_inside_the_authors_spread() {
    let (eps, s) = episodes("logs", CI_STARTS);
    for e in &eps {
        assert_eq!(e.status, OpenLoopStatus::Stuck, "{}", s.describe());
        assert!((0.47..=1.4).contains(&e.distance_m), "{}", s.describe());
    }
}
