//! Compiles a [`RobotModel`] and a [`TerrainSpec`] into a Rapier [`PhysicsWorld`].
//!
//! - The robot is one multibody: the trunk is its root (a free 6-DoF joint) and every leg joint a
//!   revolute joint about the parent's `+y` with limits and a force-based motor.
//! - Every body gets the model's mass, centre of mass and full inertia tensor (as principal moments
//!   and axes); the colliders have zero mass properties so they add nothing, and the result is
//!   checked against the model (see [`check_mass_properties`] for the Rapier pitfall this avoids).
//! - The trunk's Rapier frame is put at its centre of mass (parallel to the trunk frame): Rapier
//!   0.36.1 integrates a free multibody root's position with its centre-of-mass velocity, which is
//!   only consistent when the two coincide. Leg bodies keep the model's frames (origin on the joint
//!   axis).
//! - Robot colliders collide with the terrain only; terrain colliders are a half-space `z <= 0`,
//!   boxes and cylinders. Every collider uses the friction combine rule of the spec's contact
//!   model (`Max` without one, so a contact's friction is the larger of its two colliders'
//!   coefficients, MuJoCo's rule); the model's normal contact sets the contact softness
//!   ([`crate::contact`]).

use crate::convert::{real, rotation, vector};
use crate::faithful::{self, PassiveSlot, TendonSlot};
use crate::rapier::na::Unit;
use crate::rapier::prelude::*;
use crate::servo::Servo;
use crate::settings::RapierSettings;
use rat_core::leg::NUM_JOINTS;
use rat_core::model::{GeomModel, GeomShape, RobotModel};
use rat_core::nalgebra::{UnitQuaternion, Vector3};
use rat_core::spec::{ContactModel, Preset, TerrainShape, TerrainSpec};

/// Collision group of every robot collider.
pub(crate) const ROBOT: Group = Group::GROUP_1;
/// Collision group of every terrain collider.
pub(crate) const TERRAIN: Group = Group::GROUP_2;

/// One actuated joint in the Rapier world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct JointSlot {
    /// Link id of the joint's child body in the multibody.
    pub link: usize,
    /// Index of the joint's coordinate in the multibody's generalized vectors.
    pub dof: usize,
    /// The servo.
    pub servo: Servo,
    /// The motor damping coefficient `c` realising the servo law (N m s/rad).
    pub motor_damping: f64,
}

/// Where the robot is in a compiled world.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RobotHandles {
    /// The trunk's rigid body (the multibody root).
    pub trunk: RigidBodyHandle,
    /// Every body, in the model's order.
    pub bodies: Vec<RigidBodyHandle>,
    /// The robot's multibody.
    pub multibody: MultibodyIndex,
    /// Degrees of freedom of the multibody (6 + 8).
    pub ndofs: usize,
    /// The actuated joints in the crate-wide order.
    pub joints: [JointSlot; NUM_JOINTS],
    /// Foot colliders, LF, RF, LH, RH.
    pub feet: [ColliderHandle; 4],
    /// The trunk's centre of mass in the trunk frame (m): the origin of its Rapier frame.
    pub trunk_com: Vector3<f64>,
    /// Foot points in their shank's frame (m), LF, RF, LH, RH.
    pub foot_tips: [Vector3<f64>; 4],
    /// Body of each foot (index into `bodies`).
    pub foot_bodies: [usize; 4],
    /// Every collider with its geom or obstacle name (`"ground"` for the half-space).
    pub collider_names: Vec<(ColliderHandle, String)>,
    /// The terrain's colliders: the ground, then the obstacles in the spec's order.
    pub terrain_colliders: Vec<ColliderHandle>,
    /// Every robot collider with its body and geom index in the model.
    pub geom_colliders: Vec<(usize, usize, ColliderHandle)>,
    /// The passive sprung joints (the faithful twin's knees and ankles), the model's order.
    pub passive: Vec<PassiveSlot>,
    /// The leg tendons (the faithful twin's), LF, RF, LH, RH.
    pub tendons: Vec<TendonSlot>,
}

fn robot_groups() -> InteractionGroups {
    InteractionGroups::new(ROBOT, TERRAIN, InteractionTestMode::And)
}

fn terrain_groups() -> InteractionGroups {
    InteractionGroups::new(TERRAIN, ROBOT, InteractionTestMode::And)
}

fn pose(translation: &Vector3<f64>, rot: &UnitQuaternion<f64>) -> Pose {
    Pose::from_parts(vector(translation), rotation(rot))
}

/// Rapier's integration parameters for a model timestep `dt` (s).
pub(crate) fn integration_parameters(dt: f64, s: &RapierSettings) -> IntegrationParameters {
    let contact = SpringCoefficients::new(
        real(s.contact_natural_frequency_hz),
        real(s.contact_damping_ratio),
    );
    IntegrationParameters {
        dt: real(dt),
        num_solver_iterations: s.substeps,
        num_internal_pgs_iterations: s.pgs_iterations,
        num_internal_stabilization_iterations: s.stabilization_iterations,
        length_unit: real(s.length_unit_m),
        contact_recycling: s.contact_recycling,
        static_contact_softness: contact,
        friction_in_bias_pass: s.friction_in_bias_pass,
        ..IntegrationParameters::default()
    }
}

/// Adds the terrain's colliders, returning them with their names (the ground first).
fn add_terrain(
    world: &mut PhysicsWorld,
    terrain: &TerrainSpec,
    rule: CoefficientCombineRule,
) -> Vec<(ColliderHandle, String)> {
    let ground = ColliderBuilder::halfspace(Unit::new_unchecked(Vector::Z))
        .friction(real(terrain.friction.sliding))
        .friction_combine_rule(rule)
        .collision_groups(terrain_groups());
    let mut names = vec![(world.colliders.insert(ground), "ground".to_string())];
    for o in &terrain.obstacles {
        let rot = UnitQuaternion::from_rotation_matrix(&o.rotation());
        let (builder, rot) = match o.shape {
            TerrainShape::Box { half_extents_m: h } => (
                ColliderBuilder::cuboid(real(h[0]), real(h[1]), real(h[2])),
                rot,
            ),
            TerrainShape::Cylinder {
                radius_m,
                half_length_m,
            } => {
                // Rapier's cylinder axis is its local y, the spec's its local z: turn local y onto
                // local z first (a rotation of +90 degrees about x), then apply the spec's rotation.
                let y_to_z = UnitQuaternion::from_axis_angle(
                    &Vector3::x_axis(),
                    std::f64::consts::FRAC_PI_2,
                );
                (
                    ColliderBuilder::cylinder(real(half_length_m), real(radius_m)),
                    rot * y_to_z,
                )
            }
        };
        let c = builder
            .position(pose(&Vector3::from(o.position_m), &rot))
            .friction(real(o.friction_or(terrain.friction).sliding))
            .friction_combine_rule(rule)
            .collision_groups(terrain_groups());
        names.push((world.colliders.insert(c), o.name.clone()));
    }
    names
}

/// A collider for a geom of a body whose Rapier frame is offset by `offset` from its model frame.
///
/// Capsules are built from their end points with the collider at the body's origin, other shapes
/// with a pose. Every collider has exactly zero mass properties: the body's come from the model
/// (see [`check_mass_properties`]).
pub(crate) fn collider_of(g: &GeomModel, offset: &Vector3<f64>) -> ColliderBuilder {
    let b = match g.shape {
        GeomShape::Capsule { radius, .. } => {
            let (a, b) = g.capsule_endpoints().expect("a capsule has end points");
            ColliderBuilder::capsule_from_endpoints(
                vector(&(a - offset)),
                vector(&(b - offset)),
                real(radius),
            )
        }
        GeomShape::Box { half_extents: h } => {
            ColliderBuilder::cuboid(real(h.x), real(h.y), real(h.z))
                .position(pose(&(g.position - offset), &g.rotation))
        }
        GeomShape::Sphere { radius } => {
            ColliderBuilder::ball(real(radius)).position(pose(&(g.position - offset), &g.rotation))
        }
        GeomShape::Cylinder {
            radius,
            half_length,
        } => {
            // Rapier's cylinder lies along its local y; the model's along local z.
            let y_to_z =
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
            ColliderBuilder::cylinder(real(half_length), real(radius))
                .position(pose(&(g.position - offset), &(g.rotation * y_to_z)))
        }
    };
    b.mass_properties(MassProperties::default())
}

/// Checks that Rapier's mass properties of every body are the model's.
///
/// Rapier sums the mass properties of a body's colliders and its additional ones; a sum with a
/// non-zero term re-diagonalises the inertia with glamx 0.3's 3x3 eigensolver, which returns wrong
/// principal axes for tensors below about 1e-5 kg m^2 (an absolute `1e-20` threshold on products
/// of four inertia entries), i.e. for every gram-scale leg link. Colliders with exactly zero mass
/// properties at the body's origin (the capsules) keep the sum out of that path; offset colliders
/// (boxes, spheres of the trunk) go through it, which is exact for the trunk's tensor. This check
/// turns any remaining mismatch into a build error instead of silently wrong dynamics.
pub(crate) fn check_mass_properties(
    rigid_bodies: &mut RigidBodySet,
    colliders: &ColliderSet,
    model: &RobotModel,
    bodies: &[RigidBodyHandle],
) -> Result<(), String> {
    // 1e-8 in f64: the faithful twin's randomised reels (two equal principal moments near
    // 4e-8 kg m^2) come back from Rapier 1.3e-9 off (relative to the tensor's norm, i.e. 1e-16
    // kg m^2), which 1e-9 refused.
    let tol = if crate::DOUBLE_PRECISION { 1e-8 } else { 1e-4 };
    for (i, (b, h)) in model.bodies.iter().zip(bodies).enumerate() {
        let rb = &mut rigid_bodies[*h];
        rb.recompute_mass_properties_from_colliders(colliders);
        let mp = rb.mass_properties().local_mprops;
        let offset = if i == 0 { b.com } else { Vector3::zeros() };
        let com = crate::convert::vector3(mp.local_com) + offset;
        let inertia = mp.reconstruct_inertia_matrix();
        let mut worst: f64 = (crate::convert::f(mp.mass()) - b.mass_kg).abs() / b.mass_kg;
        worst = worst.max((com - b.com).norm() / b.com.norm().max(1e-3));
        for r in 0..3 {
            for c in 0..3 {
                let got = crate::convert::f(inertia.col(c)[r]);
                worst = worst.max((got - b.inertia[(r, c)]).abs() / b.inertia.norm());
            }
        }
        if worst.is_nan() || worst > tol {
            return Err(format!(
                "Rapier's mass properties of body {} deviate from the model by {worst:e} (relative); Rapier has {mp:?}",
                b.name
            ));
        }
    }
    Ok(())
}

/// Offset of body `b`'s Rapier frame from its model frame, in the model frame (m): the trunk's
/// centre of mass for the free root, zero for the legs.
pub(crate) fn frame_offset(model: &RobotModel, b: usize) -> Vector3<f64> {
    if model.bodies[b].parent.is_none() {
        model.bodies[b].com
    } else {
        Vector3::zeros()
    }
}

/// The model's mass properties of body `i` in its Rapier frame.
pub(crate) fn mass_properties(model: &RobotModel, i: usize) -> MassProperties {
    let b = &model.bodies[i];
    let (moments, axes) = b.principal_inertia();
    MassProperties::with_principal_inertia_frame(
        vector(&(b.com - frame_offset(model, i))),
        real(b.mass_kg),
        vector(&moments),
        rotation(&axes),
    )
}

/// Anchor of joint `j` in its parent's Rapier frame (m).
pub(crate) fn joint_anchor(model: &RobotModel, j: usize) -> Vector3<f64> {
    let jm = &model.joints[j];
    model.bodies[jm.child].position_in_parent - frame_offset(model, jm.parent)
}

/// Builds the world with the robot at zero joint angles, trunk frame at the origin, under the
/// spec's contact model `contact` (`None`: the settings' contact, or the faithful twin's).
///
/// # Errors
/// A message when Rapier refuses the kinematic tree (a joint that would close a loop).
pub(crate) fn build(
    model: &RobotModel,
    terrain: &TerrainSpec,
    contact: Option<ContactModel>,
    s: &RapierSettings,
) -> Result<(PhysicsWorld, RobotHandles), String> {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, real(-model.gravity_mps2));
    world.integration_parameters = integration_parameters(model.timestep_s, s);
    if let Some((hz, zeta)) = model
        .dynamics
        .and_then(|d| faithful::contact_softness(&d, s.faithful_contact))
    {
        // The faithful twin carries its own contact softness (MuJoCo's), mapped as
        // `faithful::contact_softness` says; it replaces the settings' contact values.
        world.integration_parameters.static_contact_softness =
            SpringCoefficients::new(real(hz), real(zeta));
        world.integration_parameters.contact_softness =
            SpringCoefficients::new(real(hz), real(zeta));
    }
    match contact {
        None => {}
        // Rapier's own defaults: the settings' contact, also for the faithful twin.
        Some(ContactModel::Preset(Preset::Rapier)) => {
            world.integration_parameters = integration_parameters(model.timestep_s, s);
        }
        Some(m) => {
            let h = model.timestep_s / s.substeps as f64;
            let (hz, zeta) = crate::contact::softness(&m.parameters().normal, h);
            let spring = SpringCoefficients::new(real(hz), real(zeta));
            world.integration_parameters.static_contact_softness = spring;
            world.integration_parameters.contact_softness = spring;
        }
    }
    let rule = crate::contact::combine_rule(crate::contact::model_combine(contact));
    // The spec's rebound as Rapier's restitution (0, Rapier's default, without a model).
    let bounce = match contact {
        Some(m) if m != ContactModel::Preset(Preset::Rapier) => {
            crate::contact::restitution(&m.parameters().normal, &crate::contact::CALIBRATION)
        }
        _ => 0.0,
    };
    let mut collider_names = add_terrain(&mut world, terrain, rule);
    let terrain_colliders = collider_names.iter().map(|(h, _)| *h).collect();
    let mut geom_colliders = vec![];

    let trunk_com = model.bodies[0].com;
    let offset = |b: usize| frame_offset(model, b);
    // Model frame origins in the world at zero joint angles (all frames parallel to the world).
    let mut origin: Vec<Vector3<f64>> = Vec::with_capacity(model.bodies.len());
    let mut bodies = Vec::with_capacity(model.bodies.len());
    let mut feet = [ColliderHandle::invalid(); 4];
    for (i, b) in model.bodies.iter().enumerate() {
        let o = match b.parent {
            Some(p) => origin[p] + b.position_in_parent,
            None => Vector3::zeros(),
        };
        origin.push(o);
        let mprops = mass_properties(model, i);
        let rb = if b.parent.is_none() && s.fixed_trunk {
            RigidBodyBuilder::fixed()
        } else {
            RigidBodyBuilder::dynamic()
        };
        let rb = rb
            .translation(vector(&(o + offset(i))))
            .additional_mass_properties(mprops)
            .can_sleep(false);
        let handle = world.bodies.insert(rb);
        for (k, g) in b.geoms.iter().enumerate().filter(|(_, g)| g.collide) {
            let c = collider_of(g, &offset(i))
                .friction(real(g.friction.sliding))
                .friction_combine_rule(rule)
                .collision_groups(robot_groups());
            let c = if bounce > 0.0 {
                c.restitution(real(bounce))
                    .restitution_combine_rule(CoefficientCombineRule::Max)
            } else {
                c
            };
            let ch = world
                .colliders
                .insert_with_parent(c, handle, &mut world.bodies);
            collider_names.push((ch, g.name.clone()));
            geom_colliders.push((i, k, ch));
            if let Some(leg) = g.foot {
                feet[leg.index()] = ch;
            }
        }
        bodies.push(handle);
    }

    let h = model.timestep_s / s.substeps as f64;
    let mut slots = Vec::with_capacity(NUM_JOINTS);
    for (j, jm) in model.joints.iter().enumerate() {
        let servo = Servo::of(jm);
        let motor_damping = servo.motor_damping(s.servo_law, h);
        let anchor = joint_anchor(model, j);
        let joint = RevoluteJointBuilder::new(vector(&jm.axis))
            .local_anchor1(vector(&anchor))
            .local_anchor2(Vector::ZERO)
            .limits([real(jm.range_rad.0), real(jm.range_rad.1)])
            .motor_model(MotorModel::ForceBased)
            .motor_position(0.0, real(servo.kp), real(motor_damping))
            .motor_max_force(real(servo.torque_limit))
            .contacts_enabled(false)
            .build();
        world
            .multibody_joints
            .insert(bodies[jm.parent], bodies[jm.child], joint, true)
            .ok_or_else(|| {
                format!(
                    "Rapier refused joint {j} ({}) of the kinematic tree",
                    jm.name
                )
            })?;
        slots.push((jm.child, servo, motor_damping));
    }
    let mut passive = Vec::with_capacity(model.passive_joints.len());
    for (p, pj) in model.passive_joints.iter().enumerate() {
        let (slot, joint) = faithful::passive_joint(model, p, h);
        world
            .multibody_joints
            .insert(bodies[pj.parent], bodies[pj.child], joint, true)
            .ok_or_else(|| format!("Rapier refused passive joint {p} ({})", pj.name))?;
        passive.push((pj.child, slot));
    }

    let trunk = bodies[0];
    let root = *world
        .multibody_joints
        .rigid_body_link(trunk)
        .ok_or("the trunk is not in a multibody")?;
    {
        let mb = world
            .multibody_joints
            .get_multibody_mut(root.multibody)
            .ok_or("missing multibody")?;
        mb.set_self_contacts_enabled(false);
        // The root's type (free or fixed, 6 or 0 DoFs) is settled by the first forward
        // kinematics; the DoF indices below depend on it.
        mb.forward_kinematics(&world.bodies, true);
    }
    let mut joints = Vec::with_capacity(NUM_JOINTS);
    for (child, servo, motor_damping) in slots {
        let link = *world
            .multibody_joints
            .rigid_body_link(bodies[child])
            .ok_or("a leg body is not in a multibody")?;
        if link.multibody != root.multibody {
            return Err("the legs are not all in the trunk's multibody".into());
        }
        let mb = world
            .multibody_joints
            .get_multibody(root.multibody)
            .ok_or("missing multibody")?;
        let dof = mb
            .link(link.id)
            .ok_or("missing multibody link")?
            .assembly_id();
        joints.push(JointSlot {
            link: link.id,
            dof,
            servo,
            motor_damping,
        });
    }
    let mut passive_slots = Vec::with_capacity(passive.len());
    for (child, mut slot) in passive {
        let link = *world
            .multibody_joints
            .rigid_body_link(bodies[child])
            .ok_or("a leg body is not in a multibody")?;
        if link.multibody != root.multibody {
            return Err("the legs are not all in the trunk's multibody".into());
        }
        let mb = world
            .multibody_joints
            .get_multibody(root.multibody)
            .ok_or("missing multibody")?;
        slot.link = link.id;
        slot.dof = mb
            .link(link.id)
            .ok_or("missing multibody link")?
            .assembly_id();
        passive_slots.push(slot);
    }
    let mb = world
        .multibody_joints
        .get_multibody_mut(root.multibody)
        .ok_or("missing multibody")?;
    let ndofs = mb.ndofs();
    // Rapier puts a default damping of 0.1 on every angular DoF, the free root's included.
    mb.damping_mut().fill(0.0);
    for slot in &joints {
        mb.damping_mut()[slot.dof] = real(slot.servo.damping);
        mb.armature_mut()[slot.dof] = real(slot.servo.armature);
    }
    // Passive joints: the damping is in their motor row (MuJoCo's Euler law), the armature here.
    for slot in &passive_slots {
        mb.armature_mut()[slot.dof] = real(slot.armature);
    }
    let joints: [JointSlot; NUM_JOINTS] = joints
        .try_into()
        .map_err(|_| "the model does not have 8 joints")?;
    if feet.contains(&ColliderHandle::invalid()) {
        return Err("the model lacks a colliding foot geom on some leg".into());
    }
    check_mass_properties(&mut world.bodies, &world.colliders, model, &bodies)?;
    let foot_tips = model.feet.map(|f| f.tip);
    let foot_bodies = model.feet.map(|f| f.body);
    Ok((
        world,
        RobotHandles {
            trunk,
            bodies,
            multibody: root.multibody,
            ndofs,
            joints,
            feet,
            trunk_com,
            passive: passive_slots,
            tendons: faithful::tendon_slots(model),
            foot_tips,
            foot_bodies,
            collider_names,
            terrain_colliders,
            geom_colliders,
        },
    ))
}
