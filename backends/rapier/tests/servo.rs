//! The servo emulation against the law it emulates: step responses on a fixed stand compared with
//! a one-DoF integration of the same law, and static torques against gravity.

use rat_core::backend::{InitialState, PhysicsBackend};
use rat_core::env::Env;
use rat_core::leg::{JointKind, Leg, joint_index};
use rat_core::model::RobotModel;
use rat_core::nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use rat_rapier::{RapierBackend, RapierSettings, Servo, ServoLaw};

/// The backend on the fixed stand, 1 m above the ground, in the standing pose.
fn stand(law: ServoLaw) -> (RapierBackend, RobotModel, InitialState) {
    let scene = CompiledScene::shipped("flat").unwrap();
    let settings = RapierSettings {
        servo_law: law,
        fixed_trunk: true,
        ..RapierSettings::default()
    };
    let env = Env::new(
        RapierBackend::with_settings(&scene, settings).unwrap(),
        &scene,
    );
    let mut init = env.initial_state(0);
    init.body_position_m = Vector3::new(0.0, 0.0, 1.0);
    init.body_orientation = UnitQuaternion::identity();
    let model = env.model().clone();
    (env.into_backend(), model, init)
}

/// Inertia of the shank about the knee axis, and its gravity torque about `+y` for an absolute
/// shank angle `theta` (kg m^2, N m).
fn shank(model: &RobotModel, leg: Leg) -> (f64, impl Fn(f64) -> f64) {
    let b = &model.bodies[model.feet[leg.index()].body];
    let c = b.com;
    let inertia = b.inertia[(1, 1)] + b.mass_kg * (c.x * c.x + c.z * c.z);
    let (m, g) = (b.mass_kg, model.gravity_mps2);
    (inertia, move |theta: f64| {
        m * g * (Rotation3::from_axis_angle(&Vector3::y_axis(), theta) * c).x
    })
}

/// A step of a joint from `q0` to `target` (rad) with its parent link at `hip` (rad), `n` steps of
/// `h` (s).
#[derive(Clone, Copy)]
struct Step {
    hip: f64,
    q0: f64,
    target: f64,
    h: f64,
    n: usize,
}

/// One-DoF integration of MuJoCo's implicit-fast step for the servo law (what the Rapier motor
/// must reproduce): `(I + armature) (v' - v) = h (clamp(kp (q* - q) - g v') - damping v' + gravity)`
/// with `g` the law's velocity gain, solved exactly for the unclamped and the clamped branches.
/// Returns `(q, torque)` after every step.
fn reference(
    servo: &Servo,
    law: ServoLaw,
    inertia: f64,
    gravity: impl Fn(f64) -> f64,
    step: Step,
) -> Vec<(f64, f64)> {
    let Step {
        hip,
        q0,
        target,
        h,
        n,
    } = step;
    let i = inertia + servo.armature;
    let gain = servo.velocity_gain(law, h);
    let (mut q, mut v) = (q0, 0.0);
    let mut out = vec![];
    for _ in 0..n {
        let tg = gravity(hip + q);
        // Unclamped: i (v' - v) = h (kp (q* - q) - gain v' - damping v' + tg).
        let mut v1 =
            (i * v + h * (servo.kp * (target - q) + tg)) / (i + h * (gain + servo.damping));
        let mut tau = servo.kp * (target - q) - gain * v1;
        if tau.abs() > servo.torque_limit {
            tau = servo.torque_limit.copysign(tau);
            v1 = (i * v + h * (tau + tg)) / (i + h * servo.damping);
        }
        v = v1;
        q += h * v;
        out.push((q, tau));
    }
    out
}

fn step_response(law: ServoLaw, delta: f64) -> (f64, f64, f64) {
    let (mut b, model, init) = stand(law);
    b.reset(&init).unwrap();
    b.set_joint_targets(&init.joint_targets);
    let j = joint_index(Leg::LF, JointKind::Knee);
    let hip = init.joint_angles[joint_index(Leg::LF, JointKind::Hip)];
    let mut targets = init.joint_targets;
    targets[j] += delta;
    b.set_joint_targets(&targets);
    let servo = Servo::of(&model.joints[j]);
    let (inertia, gravity) = shank(&model, Leg::LF);
    let n = 60;
    let step = Step {
        hip,
        q0: init.joint_angles[j],
        target: targets[j],
        h: b.model().scene().timestep_s(),
        n,
    };
    let reference = reference(&servo, law, inertia, gravity, step);
    let (mut max_q_err, mut max_tau_err, mut peak) = (0.0f64, 0.0f64, f64::NEG_INFINITY);
    for (q_ref, tau_ref) in reference {
        b.step().unwrap();
        let f = b.sensors().unwrap();
        max_q_err = max_q_err.max((f.joint_positions[j] - q_ref).abs());
        max_tau_err = max_tau_err.max((f.joint_torques[j] - tau_ref).abs());
        peak = peak.max(f.joint_positions[j] - init.joint_angles[j]);
    }
    (max_q_err / delta, max_tau_err, (peak - delta) / delta)
}

#[test]
fn small_step_follows_the_mujoco_law() {
    // 1 mrad: kp * step = 0.3 N m, inside the 0.4 N m limit, so the law is linear.
    let (q_err, tau_err, overshoot) = step_response(ServoLaw::MujocoImplicitFast, 1e-3);
    assert!(
        q_err < 0.01,
        "trajectory deviates from the MuJoCo law by {:.2} % of the step",
        q_err * 100.0
    );
    assert!(tau_err < 0.01 * 0.3, "torque deviates by {tau_err} N m");
    // kd 0.3 on 3e-4 kg m^2 of armature: damping ratio 0.5, a visible overshoot.
    assert!(overshoot > 0.1, "overshoot {overshoot}");
}

#[test]
fn large_step_saturates_at_the_torque_limit() {
    let (q_err, tau_err, _) = step_response(ServoLaw::MujocoImplicitFast, 0.3);
    assert!(
        q_err < 0.01,
        "trajectory deviates by {:.2} % of the step",
        q_err * 100.0
    );
    assert!(tau_err < 0.01 * 0.4, "torque deviates by {tau_err} N m");
}

#[test]
fn backward_euler_law_is_the_overdamped_alternative() {
    let (q_err, _, overshoot) = step_response(ServoLaw::BackwardEuler, 1e-3);
    assert!(
        q_err < 0.01,
        "trajectory deviates from the backward-Euler law by {:.2} % of the step",
        q_err * 100.0
    );
    // kd + kp h = 0.9 N m s/rad: a damping ratio of 1.5 (the discrete law still overshoots by
    // 1.6 % at omega h = 2), against 34 % under the MuJoCo law.
    assert!(overshoot < 0.05, "overshoot {overshoot}");
    let (_, _, mujoco) = step_response(ServoLaw::MujocoImplicitFast, 1e-3);
    assert!(mujoco > 0.25, "MuJoCo-law overshoot {mujoco}");
}

#[test]
#[cfg_attr(
    not(feature = "f64"),
    ignore = "an f32 joint angle cannot resolve the 4e-7 rad servo deflection under a leg's weight"
)]
fn holding_torques_balance_gravity() {
    let (mut b, model, mut init) = stand(ServoLaw::MujocoImplicitFast);
    // Thighs swung 0.6 rad from vertical, so the gravity torques are large.
    for leg in Leg::ALL {
        let hip = joint_index(leg, JointKind::Hip);
        init.joint_angles[hip] = 0.6;
        init.joint_targets[hip] = 0.6;
    }
    b.reset(&init).unwrap();
    b.set_joint_targets(&init.joint_targets);
    for _ in 0..500 {
        b.step().unwrap();
    }
    let f = b.sensors().unwrap();
    let g = model.gravity_mps2;
    let frames = model.body_frames(&f.joint_positions);
    for leg in Leg::ALL {
        for (kind, bodies) in [
            (
                JointKind::Hip,
                vec![1 + 2 * leg.index(), 2 + 2 * leg.index()],
            ),
            (JointKind::Knee, vec![2 + 2 * leg.index()]),
        ] {
            let j = joint_index(leg, kind);
            let axis = frames[model.joints[j].child].0;
            // Gravity torque about +y of the links beyond the joint: m g dx.
            let gravity: f64 = bodies
                .iter()
                .map(|&k| {
                    let (o, a) = frames[k];
                    let c =
                        o + Rotation3::from_axis_angle(&Vector3::y_axis(), a) * model.bodies[k].com;
                    model.bodies[k].mass_kg * g * (c.x - axis.x)
                })
                .sum();
            let servo = f.joint_torques[j];
            println!(
                "{}: servo {servo:.6e} N m, gravity {gravity:.6e} N m",
                model.joints[j].name
            );
            assert!(
                (servo + gravity).abs() < 1e-9 + 1e-5 * gravity.abs(),
                "{}: servo {servo:.6} N m against gravity {gravity:.6} N m",
                model.joints[j].name
            );
            assert!(gravity.abs() > 1e-5 || kind == JointKind::Knee);
        }
    }
}
