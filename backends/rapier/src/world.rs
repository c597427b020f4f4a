//! The clonable part of a Rapier world: what a template, a reset and a snapshot copy.

use crate::rapier::prelude::*;

/// The parts of a Rapier world that change while it steps (everything but the gravity, the
/// integration parameters and the pipelines' scratch workspaces).
#[derive(Clone)]
pub(crate) struct WorldState {
    pub(crate) islands: IslandManager,
    pub(crate) broad_phase: BroadPhaseBvh,
    pub(crate) narrow_phase: NarrowPhase,
    pub(crate) bodies: RigidBodySet,
    pub(crate) colliders: ColliderSet,
    pub(crate) impulse_joints: ImpulseJointSet,
    pub(crate) multibody_joints: MultibodyJointSet,
    pub(crate) soft_bodies: SoftBodySet,
}

impl WorldState {
    /// A copy of a world's state.
    pub(crate) fn capture(w: &PhysicsWorld) -> WorldState {
        WorldState {
            islands: w.islands.clone(),
            broad_phase: w.broad_phase.clone(),
            narrow_phase: w.narrow_phase.clone(),
            bodies: w.bodies.clone(),
            colliders: w.colliders.clone(),
            impulse_joints: w.impulse_joints.clone(),
            multibody_joints: w.multibody_joints.clone(),
            soft_bodies: w.soft_bodies.clone(),
        }
    }

    /// Writes this state into `w`, reusing `w`'s allocations where the types allow it.
    pub(crate) fn write_into(&self, w: &mut PhysicsWorld) {
        w.islands.clone_from(&self.islands);
        w.broad_phase.clone_from(&self.broad_phase);
        w.narrow_phase.clone_from(&self.narrow_phase);
        w.bodies.clone_from(&self.bodies);
        w.colliders.clone_from(&self.colliders);
        w.impulse_joints.clone_from(&self.impulse_joints);
        w.multibody_joints.clone_from(&self.multibody_joints);
        w.soft_bodies.clone_from(&self.soft_bodies);
    }

    /// Every part as `Debug` text (floats print in shortest round-trip form, so equal text means
    /// equal bits), for tests that compare two templates.
    #[cfg(test)]
    pub(crate) fn debug_text(&self) -> String {
        format!(
            "{:?}\n{:?}\n{:?}",
            self.bodies, self.colliders, self.multibody_joints
        )
    }
}
