//! Mass properties of the compiled geoms: solid-shape inertias, principal axes and composites.

use super::{GeomModel, GeomShape};
use crate::leg::Leg;
use crate::spec::Friction;
use nalgebra::{Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};

/// Inertia of a solid shape of mass `m` about its centre, in its own axes.
pub(crate) fn solid_inertia(shape: &GeomShape, m: f64) -> Matrix3<f64> {
    match *shape {
        GeomShape::Box { half_extents: h } => {
            let (x, y, z) = (
                (2.0 * h.x).powi(2),
                (2.0 * h.y).powi(2),
                (2.0 * h.z).powi(2),
            );
            Matrix3::from_diagonal(&Vector3::new(
                m * (y + z) / 12.0,
                m * (x + z) / 12.0,
                m * (x + y) / 12.0,
            ))
        }
        GeomShape::Sphere { radius: r } => Matrix3::from_diagonal_element(0.4 * m * r * r),
        GeomShape::Capsule {
            radius: r,
            half_length: h,
        } => {
            let vc = std::f64::consts::PI * r * r * 2.0 * h;
            let vs = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
            let mc = m * vc / (vc + vs);
            let ms = m - mc;
            let axial = mc * r * r / 2.0 + ms * 0.4 * r * r;
            let lateral = mc * (r * r / 4.0 + (2.0 * h).powi(2) / 12.0)
                + ms * (0.4 * r * r + h * h + 0.75 * h * r);
            Matrix3::from_diagonal(&Vector3::new(lateral, lateral, axial))
        }
        GeomShape::Cylinder {
            radius: r,
            half_length: h,
        } => {
            let lateral = m * (3.0 * r * r + 4.0 * h * h) / 12.0;
            Matrix3::from_diagonal(&Vector3::new(lateral, lateral, 0.5 * m * r * r))
        }
    }
}

pub(crate) fn principal(i: &Matrix3<f64>) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let eig = SymmetricEigen::new(*i);
    let mut v = eig.eigenvectors;
    if v.determinant() < 0.0 {
        v.set_column(2, &(-v.column(2)));
    }
    let rot = Rotation3::from_matrix_unchecked(v);
    (eig.eigenvalues, UnitQuaternion::from_rotation_matrix(&rot))
}

/// Rotation taking local `z` onto the direction `d` (any vector, normalised here).
pub(crate) fn z_to(d: Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::z(), &d).unwrap_or_else(|| {
        // d is antiparallel to z.
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    })
}

pub(crate) fn capsule_between(
    name: String,
    a: Vector3<f64>,
    b: Vector3<f64>,
    radius: f64,
    mass_kg: f64,
    friction: Friction,
    foot: Option<Leg>,
) -> GeomModel {
    let d = b - a;
    GeomModel {
        name,
        shape: GeomShape::Capsule {
            radius,
            half_length: d.norm() / 2.0,
        },
        position: (a + b) / 2.0,
        rotation: z_to(d),
        mass_kg,
        friction,
        collide: true,
        foot,
    }
}

/// Mass, centre of mass and inertia about it of a set of geoms (uniform density per geom).
pub(crate) fn composite(geoms: &[GeomModel]) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let m: f64 = geoms.iter().map(|g| g.mass_kg).sum();
    let com = geoms
        .iter()
        .map(|g| g.position * g.mass_kg)
        .sum::<Vector3<f64>>()
        / m;
    let mut inertia = Matrix3::zeros();
    for g in geoms {
        let r = g.rotation.to_rotation_matrix();
        let local = solid_inertia(&g.shape, g.mass_kg);
        let d = g.position - com;
        inertia += r.matrix() * local * r.matrix().transpose()
            + g.mass_kg * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
    }
    (m, com, inertia)
}
