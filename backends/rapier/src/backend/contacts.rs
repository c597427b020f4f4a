//! Contact forces and reports of a [`RapierBackend`] (diagnostics; the sensors use
//! [`foot_normal_forces`](RapierBackend::foot_normal_forces)).

use super::RapierBackend;
use crate::convert::f;
use crate::rapier::prelude::*;
use crate::scene::TERRAIN;

/// One robot-terrain contact (see [`RapierBackend::contacts`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactReport {
    /// The robot geom's name (e.g. `"LF_foot"`, `"torso"`).
    pub robot_geom: String,
    /// The terrain collider's name: `"ground"` or the obstacle's name.
    pub terrain: String,
    /// Normal force of the last step (N).
    pub normal_force_n: f64,
    /// Deepest penetration (m; negative: a speculative contact not yet touching).
    pub depth_m: f64,
}

impl RapierBackend {
    /// Normal force of the terrain on each foot in the last step (N), LF, RF, LH, RH: the normal
    /// contact impulses divided by the timestep.
    pub fn foot_normal_forces(&self) -> [f64; 4] {
        self.model.robot.feet.map(|foot| {
            let impulse: f64 = self
                .world
                .narrow_phase
                .contact_pairs_with(foot)
                .filter(|p| self.is_terrain_pair(p))
                .map(|p| f(p.total_impulse_magnitude()))
                .sum();
            impulse / self.model.dt
        })
    }

    /// Deepest penetration of a robot collider into the terrain (m), 0 without contact.
    pub fn max_penetration_m(&self) -> f64 {
        let mut deepest: Real = 0.0;
        for pair in self.world.narrow_phase.contact_pairs() {
            if let Some((_, c)) = pair.find_deepest_contact() {
                deepest = deepest.max(-c.dist);
            }
        }
        f(deepest)
    }

    /// Every robot-terrain contact of the last step: which geom touches which obstacle
    /// (`"ground"` for the ground plane), with the normal force and the deepest penetration.
    /// Allocates; meant for diagnostics, not for the control loop.
    pub fn contacts(&self) -> Vec<ContactReport> {
        let name = |h: ColliderHandle| {
            self.model
                .robot
                .collider_names
                .iter()
                .find(|(c, _)| *c == h)
                .map_or_else(|| "?".to_string(), |(_, n)| n.clone())
        };
        let mut out = vec![];
        for pair in self.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (robot, terrain) = if self.is_terrain_collider(pair.collider1) {
                (pair.collider2, pair.collider1)
            } else {
                (pair.collider1, pair.collider2)
            };
            let depth = pair.find_deepest_contact().map_or(0.0, |(_, c)| f(-c.dist));
            out.push(ContactReport {
                robot_geom: name(robot),
                terrain: name(terrain),
                normal_force_n: f(pair.total_impulse_magnitude()) / self.model.dt,
                depth_m: depth,
            });
        }
        out
    }

    pub(super) fn is_terrain_collider(&self, c: ColliderHandle) -> bool {
        self.world
            .colliders
            .get(c)
            .is_some_and(|c| c.collision_groups().memberships.contains(TERRAIN))
    }

    fn is_terrain_pair(&self, pair: &ContactPair) -> bool {
        self.is_terrain_collider(pair.collider1) || self.is_terrain_collider(pair.collider2)
    }
}
