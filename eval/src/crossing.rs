//! Obstacle crossing detection from a physics trace.
//!
//! The paper reports that its learned gait passes the planks in under 6 s from touching them. Here
//! the crossing is measured from the physics trace of the episode:
//!
//! - a foot **touches an obstacle** at a physics step where the backend reports it in contact with
//!   the terrain and its end point (the foot point of the leg kinematics, placed in the world with
//!   the body pose) lies within [`CONTACT_MARGIN_M`] of the `x` range where the obstacle stands
//!   above the ground (at `y = 0`). There the ground is covered by the obstacle, so the contact is
//!   with the obstacle;
//! - `first_touch_s` is the first such step, `last_touch_s` the last one, both in seconds since the
//!   gait started (the end of settling);
//! - the **crossing time** is `last_touch_s - first_touch_s`, reported only for episodes that
//!   crossed the finish line (which lies past the last obstacle on planks and logs, so the last
//!   touch is the last foot leaving the last plank or log);
//! - `finish_s` is the time the IMU crossed the finish line.
//!
//! On terrains whose obstacles do not end before the finish line (uphill, stairs: the robot is
//! still on them when it passes) the last touch is just the last step before the episode ended, so
//! the crossing time is only meaningful on planks and logs.

use rat_core::env::TraceSample;
use rat_core::model::RobotModel;
use rat_core::nalgebra::Vector3;
use rat_core::spec::{TerrainShape, TerrainSpec};
use serde::Serialize;

/// How far (m) beyond an obstacle's above-ground `x` range a foot end point in contact still counts
/// as touching the obstacle: the foot capsule's radius (2 mm) plus 1 mm.
pub const CONTACT_MARGIN_M: f64 = 0.003;

/// Where each obstacle stands above the ground along `x` at `y = 0` (m), `[lo, hi]`, sampled every
/// 0.5 mm.
pub fn obstacle_x_ranges(terrain: &TerrainSpec) -> Vec<(f64, f64)> {
    const STEP: f64 = 0.0005;
    let mut out = vec![];
    for o in &terrain.obstacles {
        let c = o.position_m[0];
        // Search window: the obstacle's bounding sphere.
        let r = match o.shape {
            TerrainShape::Box { half_extents_m: h } => {
                (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt()
            }
            TerrainShape::Cylinder {
                radius_m,
                half_length_m,
            } => (radius_m * radius_m + half_length_m * half_length_m).sqrt(),
        };
        let n = (2.0 * r / STEP).ceil() as usize;
        let mut range: Option<(f64, f64)> = None;
        for i in 0..=n {
            let x = c - r + i as f64 * STEP;
            if o.top_at(x, 0.0).is_some_and(|z| z > 1e-9) {
                range = Some(match range {
                    None => (x, x),
                    Some((lo, _)) => (lo, x),
                });
            }
        }
        if let Some(r) = range {
            out.push(r);
        }
    }
    out
}

/// Foot end points in the world for one trace sample (m), LF, RF, LH, RH: the engine's own where
/// the trace recorded them (robots with passive joints), else from the joint angles.
pub fn feet_in_world(model: &RobotModel, s: &TraceSample) -> [Vector3<f64>; 4] {
    if let Some(feet) = s.feet_world_m {
        return feet;
    }
    let origin = s.body_position_m - s.orientation * model.imu_position;
    model
        .feet_in_trunk(&s.joint_positions)
        .map(|f| origin + s.orientation * f)
}

/// When the feet touched obstacles during an episode (s since the gait start).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Crossing {
    /// First foot contact on an obstacle (s).
    pub first_touch_s: f64,
    /// Last foot contact on an obstacle (s).
    pub last_touch_s: f64,
    /// `last_touch_s - first_touch_s` when the episode crossed the finish line, else `None` (s).
    pub crossing_s: Option<f64>,
    /// When the IMU crossed the finish line, if it did (s).
    pub finish_s: Option<f64>,
}

/// The obstacle contacts of a trace, per the module's definition; `None` if no foot touched an
/// obstacle. `gait_start_s` is the simulated time at the end of settling (s).
pub fn crossing(
    model: &RobotModel,
    terrain: &TerrainSpec,
    trace: &[TraceSample],
    gait_start_s: f64,
) -> Option<Crossing> {
    let ranges = obstacle_x_ranges(terrain);
    let mut first = None;
    let mut last = None;
    let mut finish = None;
    for s in trace.iter().filter(|s| s.rl_step > 0) {
        if finish.is_none() && s.body_position_m.x >= terrain.finish_line_x_m {
            finish = Some(s.sim_time_s - gait_start_s);
        }
        let Some(contacts) = s.foot_contacts else {
            continue;
        };
        let feet = feet_in_world(model, s);
        let touching = (0..4).any(|k| {
            contacts[k]
                && ranges.iter().any(|&(lo, hi)| {
                    feet[k].x >= lo - CONTACT_MARGIN_M && feet[k].x <= hi + CONTACT_MARGIN_M
                })
        });
        if touching {
            let t = s.sim_time_s - gait_start_s;
            first.get_or_insert(t);
            last = Some(t);
        }
    }
    let (first, last) = (first?, last?);
    Some(Crossing {
        first_touch_s: first,
        last_touch_s: last,
        crossing_s: finish.map(|_| last - first),
        finish_s: finish,
    })
}

/// Simulated time at the end of settling, where the gait starts (s): the last sample of RL step 0
/// in `trace` (0 for an empty trace).
pub fn gait_start_s(trace: &[TraceSample]) -> f64 {
    trace
        .iter()
        .take_while(|s| s.rl_step == 0)
        .last()
        .map(|s| s.sim_time_s)
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::nalgebra::UnitQuaternion;

    #[test]
    fn plank_ranges_are_where_the_planks_stand() {
        let t = TerrainSpec::named("planks").unwrap();
        let r = obstacle_x_ranges(&t);
        assert_eq!(r.len(), 3);
        for (k, &(lo, hi)) in r.iter().enumerate() {
            let c = 0.3 + 0.2 * k as f64;
            assert!(
                (lo - (c - 0.05)).abs() < 1e-3 && (hi - (c + 0.05)).abs() < 1e-3,
                "{lo} {hi}"
            );
        }
        // Logs protrude 1 cm: only +-sqrt(0.1^2 - 0.09^2) = +-43.6 mm of each stands above ground.
        let l = obstacle_x_ranges(&TerrainSpec::named("logs").unwrap());
        assert_eq!(l.len(), 7);
        assert!(((l[0].1 - l[0].0) / 2.0 - 0.0436).abs() < 1e-3);
        assert!(obstacle_x_ranges(&TerrainSpec::named("flat").unwrap()).is_empty());
    }

    fn sample(t: f64, x: f64, contacts: [bool; 4], model: &RobotModel) -> TraceSample {
        // Place the body so that the LF foot end point sits at world x = `x`.
        let q = [0.0; 8];
        let lf = model.feet_in_trunk(&q)[0];
        let origin = Vector3::new(x - lf.x, 0.0, 0.05);
        TraceSample {
            sim_time_s: t,
            rl_step: 1,
            body_position_m: origin + model.imu_position,
            orientation: UnitQuaternion::identity(),
            joint_positions: q,
            joint_targets: q,
            foot_contacts: Some(contacts),
            action: [0.0; 8],
            feet_world_m: None,
        }
    }

    #[test]
    fn crossing_runs_from_the_first_to_the_last_foot_contact_on_a_plank() {
        let model = RobotModel::compile(&rat_core::spec::RobotSpec::shipped()).unwrap();
        let t = TerrainSpec::named("planks").unwrap();
        let lf_only = [true, false, false, false];
        let trace = vec![
            sample(1.0, 0.10, lf_only, &model), // on the ground before the planks
            sample(1.5, 0.252, lf_only, &model), // front face of plank 1 (margin)
            sample(2.0, 0.40, lf_only, &model), // in the first gap: ground
            sample(3.0, 0.70, [false; 4], &model), // over plank 3 but in the air
            sample(4.0, 0.74, lf_only, &model), // on plank 3
            sample(5.0, 0.90, lf_only, &model), // past the planks
        ];
        let c = crossing(&model, &t, &trace, 0.5).unwrap();
        assert!((c.first_touch_s - 1.0).abs() < 1e-12);
        assert!((c.last_touch_s - 3.5).abs() < 1e-12);
        // The body never reached the finish line (0.95 m): no crossing time.
        assert_eq!(c.crossing_s, None);
        let mut passed = trace.clone();
        passed.push(sample(6.0, 1.2, [false; 4], &model));
        let c = crossing(&model, &t, &passed, 0.5).unwrap();
        assert!((c.crossing_s.unwrap() - 2.5).abs() < 1e-12);
        assert!(c.finish_s.is_some());
        // No contact on a plank at all.
        assert!(crossing(&model, &t, &trace[..1], 0.5).is_none());
        assert_eq!(gait_start_s(&[]), 0.0);
    }
}
