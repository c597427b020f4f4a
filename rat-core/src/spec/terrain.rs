use super::robot::Friction;
use super::{check_finite3, check_positive, parse_toml, read_file};
use crate::error::SpecError;
use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

const WHAT: &str = "terrain";

/// A terrain built from primitives every engine has: a ground plane at `z = 0` plus boxes and
/// cylinders (tilted as needed). Distances are from the robot's start position (the IMU at
/// `x = y = 0`) along the walking direction `+x` (m).
///
/// ```
/// let planks = rat_core::spec::TerrainSpec::named("planks").unwrap();
/// assert_eq!(planks.obstacles.len(), 3);
/// // The top of the middle plank is 1 cm above the ground.
/// assert!((planks.height_at(0.5, 0.0) - 0.01).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainSpec {
    /// Name (`flat`, `planks`, `uphill`, `logs`, `stairs` for the shipped ones).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Friction of the ground plane and of obstacles without their own.
    pub friction: Friction,
    /// Obstacles.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// The robot has passed the terrain when its IMU crosses this `x` (m).
    pub finish_line_x_m: f64,
}

/// One obstacle: a primitive with a pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Name (unique within the terrain).
    pub name: String,
    /// Geometry in the obstacle's local frame.
    pub shape: TerrainShape,
    /// Centre in the world frame (m).
    pub position_m: [f64; 3],
    /// Orientation as roll, pitch, yaw in degrees: `R = Rz(yaw) Ry(pitch) Rx(roll)` (the URDF
    /// convention, extrinsic X, Y, Z; MuJoCo's `euler` with `eulerseq="XYZ"`, not its default
    /// intrinsic `xyz`, which is `Rx Ry Rz`).
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// Friction of this obstacle (defaults to the terrain's).
    #[serde(default)]
    pub friction: Option<Friction>,
}

/// Terrain primitives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum TerrainShape {
    /// Box with half-extents along local `x`, `y`, `z` (m).
    Box {
        /// Half-extents (m).
        half_extents_m: [f64; 3],
    },
    /// Cylinder with its axis along local `z` (m).
    Cylinder {
        /// Radius (m).
        radius_m: f64,
        /// Half of the axial length (m).
        half_length_m: f64,
    },
}

/// The shipped terrains, in display order, with their files.
const SHIPPED: [(&str, &str); 5] = [
    ("flat", include_str!("../../../models/terrains/flat.toml")),
    (
        "planks",
        include_str!("../../../models/terrains/planks.toml"),
    ),
    (
        "uphill",
        include_str!("../../../models/terrains/uphill.toml"),
    ),
    ("logs", include_str!("../../../models/terrains/logs.toml")),
    (
        "stairs",
        include_str!("../../../models/terrains/stairs.toml"),
    ),
];

impl Obstacle {
    /// Rotation of the obstacle's local frame into the world frame.
    pub fn rotation(&self) -> Rotation3<f64> {
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        Rotation3::from_euler_angles(r, p, y)
    }

    /// Friction of this obstacle given the terrain default.
    pub fn friction_or(&self, default: Friction) -> Friction {
        self.friction.unwrap_or(default)
    }

    /// Highest point where the vertical line through `(x, y)` meets this obstacle, if it does (m).
    pub fn top_at(&self, x: f64, y: f64) -> Option<f64> {
        // The line p(t) = (x, y, 0) + t (0, 0, 1) in local coordinates.
        let rot = self.rotation();
        let c = Vector3::from(self.position_m);
        let o = rot.inverse() * (Vector3::new(x, y, 0.0) - c);
        let d = rot.inverse() * Vector3::z();
        let (t_lo, t_hi) = match self.shape {
            TerrainShape::Box { half_extents_m } => {
                let mut lo = f64::NEG_INFINITY;
                let mut hi = f64::INFINITY;
                for k in 0..3 {
                    let h = half_extents_m[k];
                    if d[k].abs() < 1e-15 {
                        if o[k].abs() > h {
                            return None;
                        }
                    } else {
                        let a = (-h - o[k]) / d[k];
                        let b = (h - o[k]) / d[k];
                        lo = lo.max(a.min(b));
                        hi = hi.min(a.max(b));
                    }
                }
                (lo, hi)
            }
            TerrainShape::Cylinder {
                radius_m,
                half_length_m,
            } => {
                // Radial part: (o.x + t d.x)^2 + (o.y + t d.y)^2 <= r^2.
                let a = d.x * d.x + d.y * d.y;
                let b = 2.0 * (o.x * d.x + o.y * d.y);
                let cc = o.x * o.x + o.y * o.y - radius_m * radius_m;
                let (mut lo, mut hi) = if a < 1e-15 {
                    if cc > 0.0 {
                        return None;
                    }
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    let disc = b * b - 4.0 * a * cc;
                    if disc < 0.0 {
                        return None;
                    }
                    let s = disc.sqrt();
                    ((-b - s) / (2.0 * a), (-b + s) / (2.0 * a))
                };
                if d.z.abs() < 1e-15 {
                    if o.z.abs() > half_length_m {
                        return None;
                    }
                } else {
                    let p = (-half_length_m - o.z) / d.z;
                    let q = (half_length_m - o.z) / d.z;
                    lo = lo.max(p.min(q));
                    hi = hi.min(p.max(q));
                }
                (lo, hi)
            }
        };
        (t_lo <= t_hi).then_some(t_hi)
    }
}

impl TerrainSpec {
    /// Names of the shipped terrains.
    pub const NAMES: [&'static str; 5] = ["flat", "planks", "uphill", "logs", "stairs"];

    /// A shipped terrain by name (`models/terrains/<name>.toml`, embedded at compile time).
    ///
    /// # Errors
    /// [`SpecError::UnknownTerrain`] listing the known names.
    pub fn named(name: &str) -> Result<TerrainSpec, SpecError> {
        let (_, text) =
            SHIPPED
                .iter()
                .find(|(n, _)| *n == name)
                .ok_or_else(|| SpecError::UnknownTerrain {
                    name: name.to_string(),
                    known: Self::NAMES.iter().map(|s| s.to_string()).collect(),
                })?;
        TerrainSpec::from_toml_str(text, &format!("models/terrains/{name}.toml"))
    }

    /// All shipped terrains in display order.
    pub fn all_shipped() -> Vec<TerrainSpec> {
        Self::NAMES
            .iter()
            .map(|n| TerrainSpec::named(n).expect("embedded terrains are validated by tests"))
            .collect()
    }

    /// Parses and validates a terrain from TOML text.
    ///
    /// # Errors
    /// [`SpecError::Parse`] for malformed TOML, [`SpecError::Invalid`] for meaningless values.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<TerrainSpec, SpecError> {
        let t: TerrainSpec = parse_toml(WHAT, origin, text)?;
        t.validate()?;
        Ok(t)
    }

    /// Loads a terrain file.
    ///
    /// # Errors
    /// [`SpecError::Io`] if unreadable, otherwise as [`from_toml_str`](Self::from_toml_str).
    pub fn load(path: impl AsRef<Path>) -> Result<TerrainSpec, SpecError> {
        let path = path.as_ref();
        TerrainSpec::from_toml_str(&read_file(path)?, &path.display().to_string())
    }

    /// Serialises to TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("terrain spec serialises to TOML")
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] naming the first offending field.
    pub fn validate(&self) -> Result<(), SpecError> {
        if self.name.is_empty() {
            return Err(SpecError::invalid(
                WHAT,
                "name",
                "\"\"",
                "must not be empty",
            ));
        }
        check_positive(WHAT, "friction.sliding", self.friction.sliding)?;
        if !self.finish_line_x_m.is_finite() {
            return Err(SpecError::invalid(
                WHAT,
                "finish_line_x_m",
                self.finish_line_x_m,
                "must be finite",
            ));
        }
        let mut names = std::collections::HashSet::new();
        for (i, o) in self.obstacles.iter().enumerate() {
            let f = format!("obstacles[{i}]");
            if !names.insert(o.name.as_str()) {
                return Err(SpecError::invalid(
                    WHAT,
                    format!("{f}.name"),
                    &o.name,
                    "duplicate obstacle name",
                ));
            }
            check_finite3(WHAT, &format!("{f}.position_m"), o.position_m)?;
            check_finite3(WHAT, &format!("{f}.rpy_deg"), o.rpy_deg)?;
            match o.shape {
                TerrainShape::Box { half_extents_m } => {
                    for (k, h) in half_extents_m.iter().enumerate() {
                        check_positive(WHAT, &format!("{f}.shape.half_extents_m[{k}]"), *h)?;
                    }
                }
                TerrainShape::Cylinder {
                    radius_m,
                    half_length_m,
                } => {
                    check_positive(WHAT, &format!("{f}.shape.radius_m"), radius_m)?;
                    check_positive(WHAT, &format!("{f}.shape.half_length_m"), half_length_m)?;
                }
            }
            if let Some(fr) = o.friction {
                check_positive(WHAT, &format!("{f}.friction.sliding"), fr.sliding)?;
            }
        }
        crate::limits::check_terrain(self)
    }

    /// Height of the terrain surface under `(x, y)`: the highest of the ground (0) and every
    /// obstacle's top (m).
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        self.obstacles
            .iter()
            .filter_map(|o| o.top_at(x, y))
            .fold(0.0, f64::max)
    }

    /// Terrain profile along the walking direction at lateral offset `y`: `n` samples
    /// `(x, height)` from `x0` to `x1` (m).
    pub fn profile(&self, x0: f64, x1: f64, y: f64, n: usize) -> Vec<(f64, f64)> {
        let n = n.max(2);
        (0..n)
            .map(|i| {
                let x = x0 + (x1 - x0) * i as f64 / (n - 1) as f64;
                (x, self.height_at(x, y))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_shipped_terrains_parse_and_round_trip() {
        for t in TerrainSpec::all_shipped() {
            let back = TerrainSpec::from_toml_str(&t.to_toml(), "rt").unwrap();
            assert_eq!(t, back);
        }
    }

    #[test]
    fn unknown_terrain_lists_known_ones() {
        let e = TerrainSpec::named("lava").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("lava") && msg.contains("planks") && msg.contains("stairs"),
            "{msg}"
        );
    }

    #[test]
    fn planks_match_the_authors_scene() {
        let t = TerrainSpec::named("planks").unwrap();
        for (x, h) in [
            (0.25 + 1e-9, 0.01),
            (0.3, 0.01),
            (0.36, 0.0),
            (0.4, 0.0),
            (0.44, 0.0),
            (0.5, 0.01),
            (0.7, 0.01),
            (0.76, 0.0),
        ] {
            assert!(
                (t.height_at(x, 0.0) - h).abs() < 1e-12,
                "x={x}: {}",
                t.height_at(x, 0.0)
            );
        }
        // 1.6 m wide.
        assert!((t.height_at(0.5, 0.79) - 0.01).abs() < 1e-12);
        assert_eq!(t.height_at(0.5, 0.81), 0.0);
        assert!(t.finish_line_x_m > 0.75);
    }

    #[test]
    fn uphill_is_a_ten_degree_slope_from_0_3_m() {
        let t = TerrainSpec::named("uphill").unwrap();
        assert!(t.height_at(0.29, 0.0).abs() < 1e-3);
        let slope = (t.height_at(1.3, 0.0) - t.height_at(0.8, 0.0)) / 0.5;
        assert!((slope - 10f64.to_radians().tan()).abs() < 1e-9, "{slope}");
        // The slope surface crosses the ground at 0.3 m.
        assert!((t.height_at(0.8, 0.0) - 0.5 * 10f64.to_radians().tan()).abs() < 1e-9);
    }

    #[test]
    fn logs_protrude_one_centimetre_every_fifteen() {
        let t = TerrainSpec::named("logs").unwrap();
        assert_eq!(t.obstacles.len(), 7);
        for k in 0..7 {
            let x = 0.40 + 0.15 * k as f64;
            assert!((t.height_at(x, 0.0) - 0.01).abs() < 1e-12, "log {k}");
        }
        // Chord half-width sqrt(0.1^2 - 0.09^2) = 0.0436 m: ground between logs.
        assert_eq!(t.height_at(0.475, 0.0), 0.0);
        assert!(t.height_at(0.44, 0.0) > 0.0);
    }

    #[test]
    fn stairs_rise_a_centimetre_per_step_to_a_platform() {
        let t = TerrainSpec::named("stairs").unwrap();
        for k in 0..7 {
            let x = 0.3 + 0.15 * k as f64;
            let h = 0.01 * (k + 1) as f64;
            assert!(
                (t.height_at(x, 0.0) - h).abs() < 1e-12,
                "step {k}: {}",
                t.height_at(x, 0.0)
            );
        }
        assert!((t.height_at(2.0, 0.0) - 0.07).abs() < 1e-12);
        assert!(t.height_at(0.2, 0.0).abs() < 1e-12);
    }

    #[test]
    fn invalid_terrain_is_rejected() {
        let text = "name = \"x\"\ndescription = \"\"\nfinish_line_x_m = 1.0\nfriction = { sliding = 1.0 }\n[[obstacles]]\nname = \"b\"\nposition_m = [0,0,0]\nshape = { type = \"box\", half_extents_m = [0.1, -0.1, 0.1] }\n";
        match TerrainSpec::from_toml_str(text, "x").unwrap_err() {
            SpecError::Invalid { field, .. } => {
                assert_eq!(field, "obstacles[0].shape.half_extents_m[1]")
            }
            e => panic!("{e}"),
        }
    }
}
