//! The open-loop table: every engine and twin on every terrain from the same noisy starts, next to
//! the authors' model ([`OpenLoopTable`], `rat-bench open-loop`, `reports/twin/`).

use super::reference::RefSummary;
use super::{AuthorsReference, OpenLoopSummary, Twin, open_loop_episodes, reference_scene};
use crate::error::EvalError;
use rat_core::engine::{EngineId, Registry};
use rat_core::io::atomic_write;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// One engine and twin on one terrain.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OpenLoopCell {
    /// Engine.
    pub engine: EngineId,
    /// Twin.
    pub twin: Twin,
    /// Terrain name.
    pub terrain: String,
    /// The figures, or `None` when the engine cannot run this twin (see `error`).
    pub summary: Option<OpenLoopSummary>,
    /// Why there are no figures.
    pub error: Option<String>,
}

/// The whole table (see the [module](self)).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OpenLoopTable {
    /// Noisy starts per cell (seeds `0..starts`).
    pub starts: u64,
    /// Clusters per episode.
    pub rl_steps: u32,
    /// Cells, terrain-major, then twin, then engine.
    pub cells: Vec<OpenLoopCell>,
    /// The authors' model per terrain (MuJoCo 3.17, their open-loop controller).
    pub authors: BTreeMap<String, RefSummary>,
}

impl OpenLoopTable {
    /// Runs every cell. A twin an engine does not support (`BackendError::Unsupported`) becomes a
    /// cell without figures that says why; every other error stops the table.
    ///
    /// # Errors
    /// [`EvalError::Config`] for no start, [`EvalError`] from a scene or an episode.
    pub fn run(
        registry: &Registry,
        engines: &[EngineId],
        twins: &[Twin],
        terrains: &[String],
        starts: u64,
        rl_steps: u32,
        reference: &AuthorsReference,
    ) -> Result<OpenLoopTable, EvalError> {
        if starts == 0 {
            return Err(EvalError::Config {
                field: "starts",
                value: "0".into(),
                reason: "at least one start",
            });
        }
        let mut cells = vec![];
        for terrain in terrains {
            for &twin in twins {
                let scene = reference_scene(twin, terrain)?;
                for &engine in engines {
                    let (summary, error) =
                        match open_loop_episodes(registry, engine, &scene, starts, rl_steps) {
                            Ok(eps) => (OpenLoopSummary::of(terrain, &eps), None),
                            Err(EvalError::Backend(
                                e @ rat_core::error::BackendError::Unsupported { .. },
                            )) => (None, Some(e.to_string())),
                            Err(EvalError::Registry(rat_core::error::RegistryError::Backend(
                                b,
                            ))) if matches!(
                                *b,
                                rat_core::error::BackendError::Unsupported { .. }
                            ) =>
                            {
                                (None, Some(b.to_string()))
                            }
                            Err(e) => return Err(e),
                        };
                    cells.push(OpenLoopCell {
                        engine,
                        twin,
                        terrain: terrain.clone(),
                        summary,
                        error,
                    });
                }
            }
        }
        let authors = terrains
            .iter()
            .filter_map(|t| reference.terrain(t).map(|r| (t.clone(), *r)))
            .collect();
        Ok(OpenLoopTable {
            starts,
            rl_steps,
            cells,
            authors,
        })
    }

    /// The table as Markdown: outcomes per terrain, then the flat posture figures.
    pub fn markdown(&self) -> String {
        let columns: Vec<(Twin, EngineId)> = {
            let mut c = vec![];
            for cell in &self.cells {
                if !c.contains(&(cell.twin, cell.engine)) {
                    c.push((cell.twin, cell.engine));
                }
            }
            c
        };
        let cell = |terrain: &str, twin: Twin, engine: EngineId| {
            self.cells
                .iter()
                .find(|c| c.terrain == terrain && c.twin == twin && c.engine == engine)
        };
        let mut terrains: Vec<&str> = vec![];
        for c in &self.cells {
            if !terrains.contains(&c.terrain.as_str()) {
                terrains.push(&c.terrain);
            }
        }
        let mut out = format!(
            "# The open-loop trot on the twins and on the authors' model\n\n\
             Open loop, a = 1 on every leg, {} noisy starts (seeds 0-{}, the evaluation noise), {} clusters after the 500-step stand; obstacles in the authors' placement. \
             Definitions: `rat_eval::open_loop` (those of `scripts/authors_reference.py`). Authors: their published model under MuJoCo 3.17 (`models/reference/authors-open-loop.json`).\n\n\
             ## Outcome: passed / stuck / fallen, distance mean (min-max) m\n\n| terrain | authors |",
            self.starts,
            self.starts - 1,
            self.rl_steps
        );
        for (t, e) in &columns {
            out += &format!(" {t}, {e} |");
        }
        out += "\n|---|---|";
        out += &"---|".repeat(columns.len());
        out += "\n";
        let outcome = |p: usize, s: usize, f: usize, mean: f64, min: f64, max: f64| {
            format!("{p}/{s}/{f}, {mean:.2} ({min:.2}-{max:.2})")
        };
        for t in &terrains {
            out += &format!("| {t} | ");
            out += &self
                .authors
                .get(*t)
                .map(|r| {
                    outcome(
                        r.passed,
                        r.stuck,
                        r.fallen,
                        r.distance_m.mean,
                        r.distance_m.min,
                        r.distance_m.max,
                    )
                })
                .unwrap_or_else(|| "-".into());
            out += " |";
            for (tw, e) in &columns {
                let text = match cell(t, *tw, *e) {
                    Some(OpenLoopCell {
                        summary: Some(s), ..
                    }) => outcome(
                        s.passed,
                        s.stuck,
                        s.fallen,
                        s.distance_mean_m,
                        s.distance_min_m,
                        s.distance_max_m,
                    ),
                    Some(OpenLoopCell { error: Some(_), .. }) => "not supported".into(),
                    _ => "-".into(),
                };
                out += &format!(" {text} |");
            }
            out += "\n";
        }
        if terrains.contains(&"flat") {
            out += &self.flat_markdown(&columns);
        }
        let errors: Vec<String> = self
            .cells
            .iter()
            .filter_map(|c| {
                c.error
                    .as_ref()
                    .map(|e| format!("- {}, {}, {}: {e}\n", c.twin, c.engine, c.terrain))
            })
            .collect();
        if !errors.is_empty() {
            out += "\n## Not supported\n\n";
            let mut seen = vec![];
            for e in errors {
                if !seen.contains(&e) {
                    out += &e;
                    seen.push(e);
                }
            }
        }
        out
    }

    fn flat_markdown(&self, columns: &[(Twin, EngineId)]) -> String {
        let mut out = String::from(
            "\n## Flat: speed, clearance and posture while trotting (from the second gait cycle)\n\n| figure | authors |",
        );
        for (t, e) in columns {
            out += &format!(" {t}, {e} |");
        }
        out += "\n|---|---:|";
        out += &"---:|".repeat(columns.len());
        out += "\n";
        let ours: Vec<Option<&OpenLoopSummary>> = columns
            .iter()
            .map(|(t, e)| {
                self.cells
                    .iter()
                    .find(|c| c.terrain == "flat" && c.twin == *t && c.engine == *e)
                    .and_then(|c| c.summary.as_ref())
            })
            .collect();
        let r = self.authors.get("flat");
        let f = r.and_then(|r| r.flat_figures);
        type Row<'a> = (
            &'a str,
            Option<f64>,
            Box<dyn Fn(&OpenLoopSummary) -> Option<f64> + 'a>,
            f64,
            usize,
        );
        let rows: Vec<Row<'_>> = vec![
            (
                "speed (m/s)",
                r.map(|r| r.speed_mps_mean),
                Box::new(|s| Some(s.speed_mean_mps)),
                1.0,
                4,
            ),
            (
                "IMU standing (mm)",
                r.map(|r| r.imu_height_stand_m_mean),
                Box::new(|s| Some(s.imu_stand_mean_m)),
                1e3,
                2,
            ),
            (
                "front foot height p95 (mm)",
                f.map(|f| f.front_foot_height_m.p95),
                Box::new(|s| s.posture.map(|p| p.front_foot_height_m.p95)),
                1e3,
                2,
            ),
            (
                "hind foot height p95 (mm)",
                f.map(|f| f.hind_foot_height_m.p95),
                Box::new(|s| s.posture.map(|p| p.hind_foot_height_m.p95)),
                1e3,
                2,
            ),
            (
                "front foot height p50 (mm)",
                f.and_then(|f| f.front_foot_height_m.p50),
                Box::new(|s| s.posture.map(|p| p.front_foot_height_m.p50)),
                1e3,
                2,
            ),
            (
                "hind foot height p50 (mm)",
                f.and_then(|f| f.hind_foot_height_m.p50),
                Box::new(|s| s.posture.map(|p| p.hind_foot_height_m.p50)),
                1e3,
                2,
            ),
            (
                "IMU trot mean (mm)",
                f.map(|f| f.imu_height_trot_m.mean),
                Box::new(|s| s.posture.map(|p| p.imu_height_m.mean)),
                1e3,
                2,
            ),
            (
                "IMU trot p5 (mm)",
                f.map(|f| f.imu_height_trot_m.p5),
                Box::new(|s| s.posture.map(|p| p.imu_height_m.p5)),
                1e3,
                2,
            ),
            (
                "IMU trot p95 (mm)",
                f.map(|f| f.imu_height_trot_m.p95),
                Box::new(|s| s.posture.map(|p| p.imu_height_m.p95)),
                1e3,
                2,
            ),
            (
                "pitch p5 (deg)",
                f.map(|f| f.pitch_rad.p5),
                Box::new(|s| s.posture.map(|p| p.pitch_rad.p5)),
                180.0 / std::f64::consts::PI,
                2,
            ),
            (
                "pitch p95 (deg)",
                f.map(|f| f.pitch_rad.p95),
                Box::new(|s| s.posture.map(|p| p.pitch_rad.p95)),
                180.0 / std::f64::consts::PI,
                2,
            ),
            (
                "roll p5 (deg)",
                f.map(|f| f.roll_rad.p5),
                Box::new(|s| s.posture.map(|p| p.roll_rad.p5)),
                180.0 / std::f64::consts::PI,
                2,
            ),
            (
                "roll p95 (deg)",
                f.map(|f| f.roll_rad.p95),
                Box::new(|s| s.posture.map(|p| p.roll_rad.p95)),
                180.0 / std::f64::consts::PI,
                2,
            ),
            (
                "front tendon at its limit (fraction)",
                f.map(|f| f.front_tendon_at_limit_fraction),
                Box::new(|s| s.posture.and_then(|p| p.front_tendon_at_limit)),
                1.0,
                3,
            ),
            (
                "hind tendon at its limit (fraction)",
                f.map(|f| f.hind_tendon_at_limit_fraction),
                Box::new(|s| s.posture.and_then(|p| p.hind_tendon_at_limit)),
                1.0,
                3,
            ),
        ];
        let fmt = |v: Option<f64>, scale: f64, digits: usize| {
            v.map(|v| format!("{:.*}", digits, v * scale))
                .unwrap_or_else(|| "-".into())
        };
        for (name, authors, get, scale, digits) in &rows {
            out += &format!("| {name} | {} |", fmt(*authors, *scale, *digits));
            for s in &ours {
                out += &format!(" {} |", fmt(s.and_then(get), *scale, *digits));
            }
            out += "\n";
        }
        out
    }

    /// Writes `README.md` and `open-loop.json` into `dir` (created), each atomically.
    ///
    /// # Errors
    /// [`EvalError::Io`] when the directory cannot be created, [`EvalError::Write`] for a file.
    pub fn write(&self, dir: &Path) -> Result<(), EvalError> {
        std::fs::create_dir_all(dir).map_err(|source| EvalError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        atomic_write(
            &dir.join("open-loop.json"),
            serde_json::to_string_pretty(self)
                .expect("the table serialises (plain numbers and strings)")
                .as_bytes(),
        )?;
        atomic_write(&dir.join("README.md"), self.markdown().as_bytes())?;
        Ok(())
    }
}
