//! The canonical scenes of [`rat_core::canonical`] built natively in Rapier, with the backend's
//! solver settings ([`RapierSettings::default`]): a free-falling box (a plain rigid body), a
//! compound pendulum (a fixed root and one revolute multibody link, no joint damping) and a box
//! sliding down a fixed slope (plain rigid body, friction combine rule `Max`).

use crate::NAME;
use crate::backend::RapierBackend;
use crate::contact::Calibration;
use crate::convert::{f, real, rotation, unit_quaternion, vector, vector3};
use crate::rapier::prelude::*;
use crate::scene::integration_parameters;
use crate::settings::RapierSettings;
use rat_core::canonical::{
    BodySample, CanonicalBackend, CanonicalScene, ContactBody, ContactSceneSpec,
};
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::nalgebra::{UnitQuaternion, Vector3};

fn build_err(message: String) -> BackendError {
    BackendError::Build {
        backend: NAME.into(),
        message,
    }
}

/// Inertia of a solid box of mass `m` and half-extents `h` about its centre (kg m^2).
fn box_inertia(m: f64, h: [f64; 3]) -> Vector3<f64> {
    let [x, y, z] = h.map(|v| (2.0 * v).powi(2));
    Vector3::new(m * (y + z) / 12.0, m * (x + z) / 12.0, m * (x + y) / 12.0)
}

fn mass_props(com: &Vector3<f64>, m: f64, principal: &Vector3<f64>) -> MassProperties {
    MassProperties::with_principal_inertia_frame(
        vector(com),
        real(m),
        vector(principal),
        Rotation::IDENTITY,
    )
}

/// How the scene's dynamic body is read.
enum Body {
    /// A plain rigid body: its velocities are current after `step`.
    Rigid(RigidBodyHandle),
    /// The pendulum's link: velocities from the multibody's generalized velocity.
    Pendulum {
        link: RigidBodyHandle,
        pivot: Vector3<f64>,
    },
}

fn world(
    scene: &CanonicalScene,
    g: f64,
    dt: f64,
    cal: &Calibration,
) -> Result<(PhysicsWorld, Body), BackendError> {
    let s = RapierSettings::default();
    let mut w = PhysicsWorld::new();
    w.gravity = Vector::new(0.0, 0.0, real(-g));
    w.integration_parameters = integration_parameters(dt, &s);
    let no_mass = MassProperties::default();
    let body = match scene {
        CanonicalScene::Contact(c) => contact_world(&mut w, c, g, dt, cal),
        CanonicalScene::FreeFall(b) => {
            let rb = RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, 0.0, real(b.height_m)))
                .additional_mass_properties(mass_props(
                    &Vector3::zeros(),
                    b.mass_kg,
                    &box_inertia(b.mass_kg, b.half_extents_m),
                ))
                .can_sleep(false);
            let h = w.bodies.insert(rb);
            let [x, y, z] = b.half_extents_m.map(real);
            w.colliders.insert_with_parent(
                ColliderBuilder::cuboid(x, y, z).mass_properties(no_mass),
                h,
                &mut w.bodies,
            );
            Body::Rigid(h)
        }
        CanonicalScene::SlidingBox(b) => {
            let q = b.orientation();
            let (half, thick) = (5.0, 0.05);
            let centre = Vector3::new(0.0, 0.0, 1.0) - b.normal() * thick;
            let slope = ColliderBuilder::cuboid(real(half), real(half), real(thick))
                .position(Pose::from_parts(vector(&centre), rotation(&q)))
                .friction(real(b.friction))
                .friction_combine_rule(CoefficientCombineRule::Max);
            w.colliders.insert(slope);
            let v = b.downhill() * b.initial_speed_mps;
            let rb = RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(
                    vector(&b.initial_position()),
                    rotation(&q),
                ))
                .linvel(vector(&v))
                .additional_mass_properties(mass_props(
                    &Vector3::zeros(),
                    b.mass_kg,
                    &box_inertia(b.mass_kg, b.half_extents_m),
                ))
                .can_sleep(false);
            let h = w.bodies.insert(rb);
            let [x, y, z] = b.half_extents_m.map(real);
            let c = ColliderBuilder::cuboid(x, y, z)
                .mass_properties(no_mass)
                .friction(real(b.friction))
                .friction_combine_rule(CoefficientCombineRule::Max);
            w.colliders.insert_with_parent(c, h, &mut w.bodies);
            Body::Rigid(h)
        }
        CanonicalScene::Pendulum(p) => {
            let pivot = Vector3::new(0.0, 0.0, p.pivot_height_m);
            let anchor = w
                .bodies
                .insert(RigidBodyBuilder::fixed().translation(vector(&pivot)));
            let com = Vector3::new(0.0, 0.0, -p.length_m);
            let sphere = Vector3::repeat(0.4 * p.mass_kg * p.bob_radius_m.powi(2));
            let link = w.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .translation(vector(&pivot))
                    .additional_mass_properties(mass_props(&com, p.mass_kg, &sphere))
                    .can_sleep(false),
            );
            let ball = ColliderBuilder::ball(real(p.bob_radius_m))
                .translation(vector(&com))
                .mass_properties(no_mass)
                .collision_groups(InteractionGroups::none());
            w.colliders.insert_with_parent(ball, link, &mut w.bodies);
            let hinge = RevoluteJointBuilder::new(Vector::Y)
                .local_anchor1(Vector::ZERO)
                .local_anchor2(Vector::ZERO)
                .build();
            w.multibody_joints
                .insert(anchor, link, hinge, true)
                .ok_or_else(|| build_err("Rapier refused the pendulum's hinge".into()))?;
            let id = *w
                .multibody_joints
                .rigid_body_link(link)
                .ok_or_else(|| build_err("the bob is not in a multibody".into()))?;
            let mb = w
                .multibody_joints
                .get_multibody_mut(id.multibody)
                .ok_or_else(|| build_err("missing multibody".into()))?;
            mb.forward_kinematics(&w.bodies, true);
            // Frictionless hinge: no default damping.
            mb.damping_mut().fill(0.0);
            mb.apply_displacements(&[real(p.initial_angle_rad)]);
            mb.forward_kinematics(&w.bodies, true);
            mb.update_rigid_bodies(&mut w.bodies, true);
            Body::Pendulum { link, pivot }
        }
    };
    Ok((w, body))
}

/// A contact scene: the scene's normal contact as Rapier's contact softness
/// ([`crate::contact::softness`]), every collider with the pair friction under `Max`.
fn contact_world(
    w: &mut PhysicsWorld,
    c: &ContactSceneSpec,
    g: f64,
    dt: f64,
    cal: &Calibration,
) -> Body {
    w.gravity = Vector::new(0.0, 0.0, real(-g * c.gravity_scale));
    let (hz, zeta) = crate::contact::softness(
        &c.normal,
        dt / w.integration_parameters.num_solver_iterations as f64,
    );
    let spring = SpringCoefficients::new(real(hz), real(zeta));
    w.integration_parameters.contact_softness = spring;
    w.integration_parameters.static_contact_softness = spring;
    let q = c.orientation();
    let thick = 0.05;
    let mu = real(c.friction);
    let ground = ColliderBuilder::cuboid(5.0, 5.0, real(thick))
        .position(Pose::from_parts(
            vector(&(c.normal() * -thick)),
            rotation(&q),
        ))
        .friction(mu)
        .friction_combine_rule(CoefficientCombineRule::Max);
    w.colliders.insert(ground);
    if c.step_height_m > 0.0 {
        let h = c.step_height_m / 2.0;
        let step = ColliderBuilder::cuboid(0.5, 0.5, real(h))
            .translation(Vector::new(real(c.step_x_m + 0.5), 0.0, real(h)))
            .friction(mu)
            .friction_combine_rule(CoefficientCombineRule::Max);
        w.colliders.insert(step);
    }
    let rb = RigidBodyBuilder::dynamic()
        .pose(Pose::from_parts(
            vector(&Vector3::from(c.position_m)),
            rotation(&q),
        ))
        .linvel(vector(&Vector3::from(c.velocity_mps)))
        .can_sleep(false);
    let h = w.bodies.insert(rb);
    let shape = match c.body {
        ContactBody::Sphere { radius_m } => ColliderBuilder::ball(real(radius_m)),
        ContactBody::Box {
            half_extents_m: [x, y, z],
        } => ColliderBuilder::cuboid(real(x), real(y), real(z)),
        ContactBody::CapsuleX {
            radius_m,
            half_length_m,
        } => ColliderBuilder::capsule_x(real(half_length_m), real(radius_m)),
    };
    let collider = shape
        .mass(real(c.mass_kg))
        .friction(mu)
        .friction_combine_rule(CoefficientCombineRule::Max)
        .restitution(real(crate::contact::restitution(&c.normal, cal)))
        .restitution_combine_rule(CoefficientCombineRule::Max);
    w.colliders.insert_with_parent(collider, h, &mut w.bodies);
    Body::Rigid(h)
}

fn sample(w: &PhysicsWorld, body: &Body, t: f64) -> BodySample {
    match body {
        Body::Rigid(h) => {
            let rb = &w.bodies[*h];
            BodySample {
                t,
                position: vector3(rb.center_of_mass()),
                velocity: vector3(rb.linvel()),
                orientation: unit_quaternion(rb.position().rotation),
                angular_velocity: vector3(rb.angvel()),
            }
        }
        Body::Pendulum { link, pivot } => {
            let rb = &w.bodies[*link];
            let omega = w
                .multibody_joints
                .rigid_body_link(*link)
                .and_then(|l| w.multibody_joints.get_multibody(l.multibody))
                .map_or(f64::NAN, |mb| f(mb.generalized_velocity()[0]));
            let position = vector3(rb.center_of_mass());
            let w_vec = Vector3::new(0.0, omega, 0.0);
            BodySample {
                t,
                position,
                velocity: w_vec.cross(&(position - pivot)),
                orientation: unit_quaternion(rb.position().rotation),
                angular_velocity: w_vec,
            }
        }
    }
}

impl CanonicalBackend for RapierBackend {
    fn engine_name() -> &'static str {
        NAME
    }

    /// # Errors
    /// [`BackendError::Build`] for a non-positive timestep or duration or a scene Rapier refuses;
    /// [`BackendError::Diverged`] if the body's state becomes non-finite.
    fn simulate(
        scene: &CanonicalScene,
        gravity_mps2: f64,
        timestep_s: f64,
        duration_s: f64,
    ) -> Result<Vec<BodySample>, BackendError> {
        run(
            scene,
            gravity_mps2,
            timestep_s,
            duration_s,
            &crate::contact::CALIBRATION,
        )
    }
}

/// A contact scene under the calibration `cal` (the fit's knob), as
/// [`CanonicalBackend::simulate`] runs it with [`crate::contact::CALIBRATION`].
///
/// # Errors
/// As [`CanonicalBackend::simulate`].
pub fn simulate_contact_with(
    c: &ContactSceneSpec,
    gravity_mps2: f64,
    timestep_s: f64,
    cal: &Calibration,
) -> Result<Vec<BodySample>, BackendError> {
    run(
        &CanonicalScene::Contact(*c),
        gravity_mps2,
        timestep_s,
        c.duration_s,
        cal,
    )
}

fn run(
    scene: &CanonicalScene,
    gravity_mps2: f64,
    timestep_s: f64,
    duration_s: f64,
    cal: &Calibration,
) -> Result<Vec<BodySample>, BackendError> {
    {
        rat_core::canonical::check_simulate_arguments(NAME, gravity_mps2, timestep_s, duration_s)?;
        let (mut w, body) = world(scene, gravity_mps2, timestep_s, cal)?;
        let n = (duration_s / timestep_s).round() as usize;
        let mut out = Vec::with_capacity(n + 1);
        // Rapier computes mass properties and the broad phase in its first step: take the initial
        // sample from the builders' state instead.
        out.push(initial_sample(scene));
        for k in 1..=n {
            w.step();
            let s = sample(&w, &body, k as f64 * timestep_s);
            let finite = s
                .position
                .iter()
                .chain(s.velocity.iter())
                .all(|v| v.is_finite());
            if !finite || !w.quarantine().bodies().is_empty() {
                return Err(BackendError::Diverged {
                    backend: NAME.into(),
                    sim_time_s: s.t,
                    reason: DivergenceReason::NonFinite {
                        quantity: "canonical body state".into(),
                    },
                });
            }
            out.push(s);
        }
        Ok(out)
    }
}

/// The scene's initial body state, from its spec.
fn initial_sample(scene: &CanonicalScene) -> BodySample {
    let at_rest = |position: Vector3<f64>, orientation: UnitQuaternion<f64>| BodySample {
        t: 0.0,
        position,
        velocity: Vector3::zeros(),
        orientation,
        angular_velocity: Vector3::zeros(),
    };
    match scene {
        CanonicalScene::FreeFall(b) => at_rest(
            Vector3::new(0.0, 0.0, b.height_m),
            UnitQuaternion::identity(),
        ),
        CanonicalScene::SlidingBox(b) => BodySample {
            velocity: b.downhill() * b.initial_speed_mps,
            ..at_rest(b.initial_position(), b.orientation())
        },
        CanonicalScene::Contact(c) => BodySample {
            velocity: Vector3::from(c.velocity_mps),
            ..at_rest(Vector3::from(c.position_m), c.orientation())
        },
        CanonicalScene::Pendulum(p) => at_rest(
            p.initial_position(),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), p.initial_angle_rad),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::canonical::{self, FreeFallSpec};
    use rat_core::testing::CanonicalTolerances;

    // Rapier's contacts are stiff: its box stops within 5 % of Coulomb's distance.
    rat_core::canonical_tests!(
        RapierBackend,
        CanonicalTolerances {
            sliding_box: 0.05,
            ..CanonicalTolerances::default()
        }
    );

    #[test]
    fn free_fall_is_semi_implicit_euler() {
        let s = FreeFallSpec::default();
        let traj = RapierBackend::simulate(&CanonicalScene::FreeFall(s), 9.81, 0.002, 1.0)
            .expect("simulate");
        let c = canonical::compare_free_fall(&s, 9.81, &traj).expect("comparison");
        // Semi-implicit Euler: the drop after n steps is g dt^2 n (n + 1) / 2, 0.2 % above g t^2 / 2.
        assert!(c.relative_error > 0.0 && c.relative_error < 0.003, "{c:?}");
    }

    #[test]
    fn inertia_helper_is_the_solid_box() {
        let i = box_inertia(1.0, [0.5, 0.5, 0.5]);
        assert!((i - Vector3::repeat(1.0 / 6.0)).norm() < 1e-15);
    }
}
