//! The authors' reference figures (`models/reference/authors-open-loop.json`, written by
//! `scripts/authors_reference.py` from their published model under MuJoCo's Python bindings): the
//! published model's per-terrain summary, typed.

use crate::error::EvalError;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Upper bound on the reference file's size (bytes); the shipped file is about 100 kB.
pub const MAX_REFERENCE_BYTES: u64 = 16 << 20;

/// The MuJoCo version of the reference run the twin is checked against.
pub const REFERENCE_MUJOCO: &str = "3.17.0";

/// Mean, smallest and largest value (m).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
pub struct Range3 {
    /// Mean.
    pub mean: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

/// 5th, 50th and 95th percentile (the median where the harness stores it).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
pub struct RefSpread {
    /// 5th percentile.
    pub p5: f64,
    /// Median, where stored.
    #[serde(default)]
    pub p50: Option<f64>,
    /// 95th percentile.
    pub p95: f64,
}

/// Mean, 5th and 95th percentile.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
pub struct RefMeanSpread {
    /// Mean.
    pub mean: f64,
    /// 5th percentile.
    pub p5: f64,
    /// 95th percentile.
    pub p95: f64,
}

/// The posture figures of the flat terrain (heights in m, angles in rad).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
pub struct RefPosture {
    /// IMU height while trotting.
    pub imu_height_trot_m: RefMeanSpread,
    /// Front foot site height above the ground.
    pub front_foot_height_m: RefSpread,
    /// Hind foot site height above the ground.
    pub hind_foot_height_m: RefSpread,
    /// Trunk pitch.
    pub pitch_rad: RefSpread,
    /// Trunk roll.
    pub roll_rad: RefSpread,
    /// Fraction of the time a front tendon is at its length limit.
    pub front_tendon_at_limit_fraction: f64,
    /// Same for the hind tendons.
    pub hind_tendon_at_limit_fraction: f64,
}

/// The published model's figures on one terrain.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
pub struct RefSummary {
    /// Noisy starts.
    pub starts: usize,
    /// Starts that passed.
    pub passed: usize,
    /// Starts stuck standing.
    pub stuck: usize,
    /// Starts fallen.
    pub fallen: usize,
    /// Distance (m).
    pub distance_m: Range3,
    /// Mean speed (m/s).
    pub speed_mps_mean: f64,
    /// Mean standing IMU height (m).
    pub imu_height_stand_m_mean: f64,
    /// Posture figures (flat only).
    #[serde(default)]
    pub flat_figures: Option<RefPosture>,
}

#[derive(Deserialize)]
struct File {
    runs: Vec<Run>,
}

#[derive(Deserialize)]
struct Run {
    mujoco: String,
    variants: BTreeMap<String, Variant>,
}

#[derive(Deserialize)]
struct Variant {
    terrains: BTreeMap<String, Terrain>,
}

#[derive(Deserialize)]
struct Terrain {
    summary: RefSummary,
}

/// The published model's figures per terrain, under MuJoCo [`REFERENCE_MUJOCO`].
#[derive(Debug, Clone, PartialEq)]
pub struct AuthorsReference {
    /// Where it was read from.
    pub path: PathBuf,
    /// Summary per terrain name.
    pub terrains: BTreeMap<String, RefSummary>,
}

impl AuthorsReference {
    /// Reads the reference file at `path`.
    ///
    /// # Errors
    /// [`EvalError::Io`] when it cannot be read, [`EvalError::Reference`] when it is larger than
    /// [`MAX_REFERENCE_BYTES`], is not the harness's JSON, or holds no published-model run under
    /// MuJoCo [`REFERENCE_MUJOCO`].
    pub fn load(path: impl AsRef<Path>) -> Result<AuthorsReference, EvalError> {
        let path = path.as_ref().to_path_buf();
        let io = |source| EvalError::Io {
            path: path.clone(),
            source,
        };
        let bad = |message: String| EvalError::Reference {
            path: path.clone(),
            message,
        };
        let len = std::fs::metadata(&path).map_err(io)?.len();
        if len > MAX_REFERENCE_BYTES {
            return Err(bad(format!(
                "{len} bytes, more than the {MAX_REFERENCE_BYTES} a reference file may have"
            )));
        }
        let text = std::fs::read_to_string(&path).map_err(io)?;
        AuthorsReference::parse(&text, path)
    }

    /// Parses the reference JSON `text`; `path` names it in errors.
    ///
    /// # Errors
    /// [`EvalError::Reference`] as for [`load`](Self::load).
    pub fn parse(text: &str, path: PathBuf) -> Result<AuthorsReference, EvalError> {
        let bad = |message: String| EvalError::Reference {
            path: path.clone(),
            message,
        };
        let file: File = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        let mut terrains = BTreeMap::new();
        for run in file
            .runs
            .into_iter()
            .filter(|r| r.mujoco == REFERENCE_MUJOCO)
        {
            if let Some(v) = run.variants.get("published") {
                for (name, t) in &v.terrains {
                    terrains.entry(name.clone()).or_insert(t.summary);
                }
            }
        }
        if terrains.is_empty() {
            return Err(bad(format!(
                "no run of the published model under MuJoCo {REFERENCE_MUJOCO}"
            )));
        }
        Ok(AuthorsReference { path, terrains })
    }

    /// The shipped reference data, `models/reference/authors-open-loop.json` (built into the
    /// crate).
    ///
    /// # Errors
    /// As [`parse`](Self::parse); the shipped file parses (tested).
    pub fn shipped() -> Result<AuthorsReference, EvalError> {
        AuthorsReference::parse(
            include_str!("../../../models/reference/authors-open-loop.json"),
            PathBuf::from("models/reference/authors-open-loop.json"),
        )
    }

    /// The summary on `terrain`, if the reference has it.
    pub fn terrain(&self, terrain: &str) -> Option<&RefSummary> {
        self.terrains.get(terrain)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_reference_has_every_terrain_with_the_flat_figures() {
        let r = AuthorsReference::shipped().unwrap();
        for t in ["flat", "planks", "uphill", "logs", "stairs"] {
            assert_eq!(r.terrain(t).unwrap().starts, 10, "{t}");
        }
        let flat = r.terrain("flat").unwrap();
        assert!((flat.speed_mps_mean - 0.156).abs() < 0.001);
        let f = flat.flat_figures.unwrap();
        assert!((f.hind_foot_height_m.p95 - 0.0073).abs() < 0.0001);
        assert_eq!(r.terrain("planks").unwrap().stuck, 10);
    }

    #[test]
    fn a_bad_reference_file_is_a_typed_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ref.json");
        std::fs::write(&p, r#"{"runs": []}"#).unwrap();
        match AuthorsReference::load(&p) {
            Err(EvalError::Reference { path, message }) => {
                assert_eq!(path, p);
                assert!(message.contains("3.17.0"), "{message}");
            }
            other => panic!("{other:?}"),
        }
        std::fs::write(&p, "not json").unwrap();
        assert!(matches!(
            AuthorsReference::load(&p),
            Err(EvalError::Reference { .. })
        ));
        assert!(matches!(
            AuthorsReference::load(dir.path().join("missing.json")),
            Err(EvalError::Io { .. })
        ));
    }
}
