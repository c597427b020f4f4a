//! The Rapier world is the compiled robot model: kinematics, masses, terrain geometry.
//!
//! These checks read Rapier's own types with `f64` tolerances, so they run in the default `f64`
//! build only (the `f32` build exists to repeat the precision comparison).
#![cfg(feature = "f64")]

use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::nalgebra::{UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_rapier::RapierBackend;

fn env(terrain: &str) -> Env<RapierBackend> {
    let scene = CompiledScene::shipped(terrain).unwrap();
    Env::new(RapierBackend::new(&scene).unwrap(), &scene)
}

#[test]
fn feet_are_where_the_model_puts_them() {
    let mut env = env("flat");
    let mut init = env.initial_state(0);
    init.body_position_m = Vector3::new(0.3, -0.2, 0.5);
    init.body_orientation = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7);
    // A pose with every joint away from zero.
    for (j, q) in init.joint_angles.iter_mut().enumerate() {
        let (lo, hi) = env.model().joints[j].range_rad;
        *q = lo + (hi - lo) * (0.3 + 0.05 * j as f64);
    }
    let model = env.model().clone();
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    let f = b.sensors().unwrap();
    for j in 0..8 {
        assert!(
            (f.joint_positions[j] - init.joint_angles[j]).abs() < 1e-12,
            "joint {j}"
        );
    }
    let expected = model.feet_in_trunk(&init.joint_angles);
    let got = b.foot_positions();
    for i in 0..4 {
        let e = init.body_position_m + init.body_orientation * expected[i];
        assert!((got[i] - e).norm() < 1e-12, "foot {i}: {} vs {}", got[i], e);
    }
    assert!((f.imu_position_world - init.body_position_m).norm() < 1e-12);
    assert!(f.orientation.angle_to(&init.body_orientation) < 1e-12);
}

#[test]
fn bodies_carry_the_model_mass_properties() {
    let mut env = env("flat");
    let mut init = env.initial_state(0);
    init.body_position_m.z = 1.0;
    init.body_orientation = UnitQuaternion::from_euler_angles(0.2, 0.1, -0.4);
    let model = env.model().clone();
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    // Rapier computes mass properties in its first step.
    b.step().unwrap();
    let f = b.sensors().unwrap();
    let frames = model.body_frames(&f.joint_positions);
    for (i, m) in model.bodies.iter().enumerate() {
        let rb = b.body(i).unwrap();
        assert!(
            (rb.mass() - m.mass_kg).abs() < 1e-15,
            "{}: {} kg",
            m.name,
            rb.mass()
        );
        let (o, a) = frames[i];
        let r_body = f.orientation * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), a);
        let com = f.imu_position_world + f.orientation * o + r_body * m.com;
        let got = Vector3::new(
            rb.center_of_mass().x,
            rb.center_of_mass().y,
            rb.center_of_mass().z,
        );
        assert!((got - com).norm() < 1e-12, "{}: COM {got} vs {com}", m.name);
        // Inertia about the COM in the body's axes (the trunk's Rapier frame is parallel to its
        // model frame, the legs' coincide with theirs).
        let i_rapier = rb
            .mass_properties()
            .local_mprops
            .reconstruct_inertia_matrix();
        for r in 0..3 {
            for c in 0..3 {
                let (x, y) = (i_rapier.col(c)[r], m.inertia[(r, c)]);
                assert!(
                    (x - y).abs() < 1e-12 * m.inertia.norm(),
                    "{} I[{r}{c}] {x} vs {y}",
                    m.name
                );
            }
        }
    }
    assert!(b.body(model.bodies.len()).is_none());
}

#[test]
fn terrain_surfaces_are_where_the_spec_puts_them() {
    use rat_rapier::rapier::prelude::{QueryFilter, Ray, Vector};
    for terrain in rat_core::spec::TerrainSpec::NAMES {
        let mut env = env(terrain);
        let spec = env.terrain().clone();
        let mut init = env.initial_state(0);
        init.body_position_m.z = 2.0;
        let b = env.backend_mut();
        b.reset(&init).unwrap();
        // Rapier builds its query structure in the first step.
        b.step().unwrap();
        let qp = b
            .world()
            .query_pipeline_with_filter(QueryFilter::exclude_dynamic());
        let mut checked = 0;
        let mut worst: f64 = 0.0;
        for ix in 0..=400 {
            let x = -0.5 + 0.01 * ix as f64 + 0.0003;
            for y in [-0.79, -0.31, 0.0, 0.17, 0.5] {
                let ray = Ray::new(Vector::new(x, y, 1.0), Vector::new(0.0, 0.0, -1.0));
                let (_, toi) = qp
                    .cast_ray(&ray, 2.0, true)
                    .expect("the ground is everywhere");
                let h = 1.0 - toi;
                let expected = spec.height_at(x, y);
                worst = worst.max((h - expected).abs());
                checked += 1;
            }
        }
        assert_eq!(checked, 401 * 5);
        // Rapier casts rays on cylinders iteratively (GJK), on planes and boxes exactly.
        println!("{terrain}: worst height difference {worst:e} m");
        assert!(
            worst < 1e-6,
            "{terrain}: Rapier's surface is {worst} m off the spec's"
        );
    }
}

#[test]
fn pair_friction_is_the_larger_coefficient() {
    for ground in [0.5, 1.0, 2.0] {
        let mut scene = Scene::shipped("flat").unwrap();
        scene.terrain.friction.sliding = ground;
        let foot = scene.robot.contact.foot_friction.sliding;
        let scene = CompiledScene::new(scene, EnvSpec::shipped()).unwrap();
        let mut env = Env::new(RapierBackend::new(&scene).unwrap(), &scene);
        let init = env.initial_state(0);
        let b = env.backend_mut();
        b.reset(&init).unwrap();
        b.set_joint_targets(&init.joint_targets);
        for _ in 0..50 {
            b.step().unwrap();
        }
        let mut n = 0;
        for foot_collider in b.foot_colliders() {
            for pair in b.world().narrow_phase.contact_pairs_with(foot_collider) {
                for m in pair.solver_manifolds() {
                    assert_eq!(m.data.friction, foot.max(ground));
                    n += 1;
                }
            }
        }
        assert!(n >= 4, "{n} foot manifolds");
    }
}

#[test]
fn robot_parts_never_collide_with_each_other() {
    let mut env = env("logs");
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    let robot: Vec<_> = b
        .world()
        .colliders
        .iter()
        .filter(|(_, c)| c.parent().is_some())
        .map(|(h, _)| h)
        .collect();
    assert_eq!(
        robot.len(),
        5 + 4 * 3,
        "torso, head, spine, hip block, tail; thigh, shank, foot per leg"
    );
    let mut terrain_contacts = 0;
    for k in 0..2000 {
        b.set_joint_targets(&mapper.map(k, [1.0; 4]).unwrap().targets);
        b.step().unwrap();
        for pair in b.world().narrow_phase.contact_pairs() {
            assert!(
                !(robot.contains(&pair.collider1) && robot.contains(&pair.collider2)),
                "robot-robot pair at step {k}"
            );
            terrain_contacts += usize::from(pair.has_any_active_contact());
        }
    }
    assert!(terrain_contacts > 2000);
}

/// The IMU readings are the derivatives of the IMU pose: velocity against a finite difference of
/// the position, gyro against one of the orientation, over a trot with impacts.
#[test]
fn imu_readings_are_the_derivatives_of_its_pose() {
    let mut env = env("flat");
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let dt = env.scene().timestep_s();
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    b.set_joint_targets(&init.joint_targets);
    for _ in 0..200 {
        b.step().unwrap();
    }
    let mut prev = b.sensors().unwrap();
    let (mut v_err, mut w_err, mut v_scale, mut n) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..1500 {
        b.set_joint_targets(&mapper.map(k, [1.0; 4]).unwrap().targets);
        b.step().unwrap();
        let f = b.sensors().unwrap();
        let v_fd = (f.imu_position_world - prev.imu_position_world) / dt;
        v_err += (v_fd - f.imu_velocity_world()).norm();
        v_scale += f.imu_velocity_world().norm();
        let w_fd = (prev.orientation.inverse() * f.orientation).scaled_axis() / dt;
        w_err += (w_fd - f.imu_gyro_body).norm();
        n += 1.0;
        prev = f;
    }
    let (v_err, w_err, v_scale) = (v_err / n, w_err / n, v_scale / n);
    println!(
        "mean velocity error {v_err:.2e} m/s at {v_scale:.3} m/s, mean gyro error {w_err:.2e} rad/s"
    );
    assert!(
        v_err < 0.02 * v_scale,
        "mean velocity error {v_err} m/s at a mean speed of {v_scale} m/s"
    );
    assert!(w_err < 0.05, "mean gyro error {w_err} rad/s");
}
