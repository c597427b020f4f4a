//! Conversions between rat-core's `f64` nalgebra types and Rapier's glam types (`f64` or `f32`
//! depending on the build, see the crate docs).

use crate::rapier::math::{Real, Rotation, Vector};
use rat_core::nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// `f64` to Rapier's scalar (exact in the `f64` build, rounded in the `f32` build).
#[inline]
#[allow(clippy::unnecessary_cast)] // a no-op in the f64 build only
pub(crate) fn real(x: f64) -> Real {
    x as Real
}

/// Rapier's scalar to `f64` (exact).
#[inline]
#[allow(clippy::useless_conversion)] // a no-op in the f64 build only
pub(crate) fn f(x: Real) -> f64 {
    f64::from(x)
}

/// A nalgebra vector as a Rapier vector.
#[inline]
pub(crate) fn vector(v: &Vector3<f64>) -> Vector {
    Vector::new(real(v.x), real(v.y), real(v.z))
}

/// A Rapier vector as a nalgebra vector.
#[inline]
pub(crate) fn vector3(v: Vector) -> Vector3<f64> {
    Vector3::new(f(v.x), f(v.y), f(v.z))
}

/// A nalgebra unit quaternion as a Rapier rotation (renormalised after rounding).
#[inline]
pub(crate) fn rotation(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(real(q.i), real(q.j), real(q.k), real(q.w)).normalize()
}

/// A Rapier rotation as a nalgebra unit quaternion (renormalised in `f64`).
#[inline]
pub(crate) fn unit_quaternion(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(f(q.w), f(q.x), f(q.y), f(q.z)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_preserve_vectors_and_rotations() {
        let v = Vector3::new(0.1, -2.5, 3.0e-3);
        assert!((vector3(vector(&v)) - v).norm() < 1e-6);
        let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let back = unit_quaternion(rotation(&q));
        assert!(back.angle_to(&q) < 1e-6);
        // The same rotation acts the same way on a vector in both libraries.
        let p = Vector3::new(0.2, 0.5, -0.7);
        let a = q * p;
        let b = vector3(rotation(&q) * vector(&p));
        assert!((a - b).norm() < 1e-6, "{a} vs {b}");
    }
}
