//! The start state of an episode: the standing pose on the terrain with the spec's seeded noise.

use crate::backend::InitialState;
use crate::model::GeomShape;
use crate::scene::CompiledScene;
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The initial state for `seed`: the standing pose ([`CompiledScene::stand`]) with uniform noise of
/// the spec's `episode.init_noise` on the `x`, `y` position, the yaw and every joint angle (clamped
/// into the joint's range), drawn in that order; the lowest foot point 1 mm above the terrain.
pub(crate) fn initial_state(scene: &CompiledScene, seed: u64) -> InitialState {
    let noise = scene.env().episode.init_noise;
    let model = scene.model();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut u = |h: f64| {
        if h > 0.0 {
            rng.random_range(-h..=h)
        } else {
            0.0
        }
    };
    let dx = u(noise.position_xy_m);
    let dy = u(noise.position_xy_m);
    let yaw = u(noise.yaw_rad);
    let mut joints = scene.stand();
    for (j, q) in joints.iter_mut().enumerate() {
        let (lo, hi) = model.joints[j].range_rad;
        *q = (*q + u(noise.joint_rad)).clamp(lo, hi);
    }
    // Lowest foot point (capsule radius below the foot tip) on the terrain, plus 1 mm.
    let feet = model.feet_in_trunk(&joints);
    let rot = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
    let radius = match model.bodies[model.feet[0].body].geoms[model.feet[0].geom].shape {
        GeomShape::Capsule { radius, .. } => radius,
        _ => 0.0,
    };
    let z = feet
        .iter()
        .map(|f| {
            let w = rot * f;
            scene.terrain().height_at(dx + w.x, dy + w.y) - w.z + radius
        })
        .fold(f64::NEG_INFINITY, f64::max)
        + 0.001;
    InitialState {
        body_position_m: Vector3::new(dx, dy, z) - rot * model.imu_position,
        body_orientation: rot,
        joint_angles: joints,
        joint_targets: joints,
    }
}
