//! The gait figures and trace tables of [`gait`](crate::gait).

use crate::error::EvalError;
use crate::gait::GaitTrace;
use crate::render::svg::{Series, lines_svg, write_svg};
use rat_core::io::atomic_write;
use rat_core::leg::Leg;
use std::path::{Path, PathBuf};

fn leg_series(t: &GaitTrace, leg: Leg, hip: bool) -> Series {
    let k = leg.index();
    Series::line(
        format!("{} {:?} foot", t.label, leg),
        t.samples
            .iter()
            .map(|s| {
                let p = if hip {
                    s.feet_hip_m[k]
                } else {
                    s.feet_world_m[k]
                };
                (p[0], p[1])
            })
            .collect(),
    )
}

fn profile_series(t: &GaitTrace) -> Series {
    let mut s = Series::line("terrain profile (y = 0)", t.profile_m.clone());
    s.dashed = true;
    s
}

/// The trace as CSV: time, body, terrain, feet (world and hip), contacts, action.
pub fn trace_csv(t: &GaitTrace) -> String {
    let mut out = String::from(
        "t_s,body_x_m,terrain_under_body_m,lf_x_m,lf_z_m,rf_x_m,rf_z_m,lh_x_m,lh_z_m,rh_x_m,rh_z_m,lf_hip_x_m,lf_hip_z_m,rf_hip_x_m,rf_hip_z_m,lh_hip_x_m,lh_hip_z_m,rh_hip_x_m,rh_hip_z_m,contact_lf,contact_rf,contact_lh,contact_rh,a_lf,a_rf,a_lh,a_rh\n",
    );
    for s in &t.samples {
        let mut f: Vec<String> = vec![
            format!("{:.4}", s.t_s),
            format!("{:.5}", s.body_x_m),
            format!("{:.5}", s.terrain_under_body_m),
        ];
        for p in s.feet_world_m.iter().chain(&s.feet_hip_m) {
            f.push(format!("{:.5}", p[0]));
            f.push(format!("{:.5}", p[1]));
        }
        f.extend(s.contacts.iter().map(|&c| u8::from(c).to_string()));
        f.extend(s.action.iter().map(|a| format!("{a:.4}")));
        out.push_str(&f.join(","));
        out.push('\n');
    }
    out
}

/// Writes the figures and traces of `traces` on `terrain` into `dir`; returns the files written.
///
/// # Errors
/// [`EvalError::Io`] if `dir` cannot be created, [`EvalError::Plot`] or [`EvalError::Write`] for a
/// file.
pub fn write_figures(
    dir: &Path,
    terrain: &str,
    traces: &[GaitTrace],
) -> Result<Vec<PathBuf>, EvalError> {
    std::fs::create_dir_all(dir).map_err(|source| EvalError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut written = vec![];
    let outcome = |t: &GaitTrace| {
        let e = &t.episode;
        let c = e
            .crossing
            .and_then(|c| c.crossing_s)
            .map(|c| format!(", crossing {c:.2} s"))
            .unwrap_or_default();
        format!(
            "{}: {:.2} m, {}{c}",
            t.label,
            e.distance_m,
            if e.passed {
                "passed"
            } else if e.fell {
                "fell"
            } else {
                "not passed"
            }
        )
    };
    for t in traces {
        let world = dir.join(format!("{}_feet_world.svg", t.label));
        write_svg(
            &world,
            lines_svg(
                &format!("Foot end points on {terrain}, world frame ({})", outcome(t)),
                "x (m)",
                "z (m)",
                &[
                    leg_series(t, Leg::LF, false),
                    leg_series(t, Leg::LH, false),
                    profile_series(t),
                ],
            ),
        )?;
        written.push(world);
        let mut ref_lf = Series::line("predefined curve a = 1, LF", t.reference_hip_m[0].clone());
        ref_lf.dashed = true;
        let mut ref_lh = Series::line("predefined curve a = 1, LH", t.reference_hip_m[1].clone());
        ref_lh.dashed = true;
        let hip = dir.join(format!("{}_feet_hip.svg", t.label));
        write_svg(
            &hip,
            lines_svg(
                &format!("Foot end points on {terrain}, hip frames ({})", outcome(t)),
                "x in the leg plane (m)",
                "z in the leg plane (m)",
                &[
                    leg_series(t, Leg::LF, true),
                    leg_series(t, Leg::LH, true),
                    ref_lf,
                    ref_lh,
                ],
            ),
        )?;
        written.push(hip);
        let csv = dir.join(format!("{}_trace.csv", t.label));
        atomic_write(&csv, trace_csv(t).as_bytes())?;
        written.push(csv);
    }
    if let Some(first) = traces.first() {
        let mut series: Vec<Series> = traces
            .iter()
            .map(|t| leg_series(t, Leg::LF, false))
            .collect();
        // The widest profile of all windows.
        let widest = traces
            .iter()
            .max_by(|a, b| {
                let w = |t: &GaitTrace| {
                    t.profile_m.last().map(|p| p.0).unwrap_or(0.0)
                        - t.profile_m.first().map(|p| p.0).unwrap_or(0.0)
                };
                w(a).total_cmp(&w(b))
            })
            .unwrap_or(first);
        series.push(profile_series(widest));
        let cmp = dir.join("feet_world_compare.svg");
        write_svg(
            &cmp,
            lines_svg(
                &format!(
                    "LF foot end point on {terrain}: {}",
                    traces
                        .iter()
                        .map(|t| t.label.as_str())
                        .collect::<Vec<_>>()
                        .join(" vs ")
                ),
                "x (m)",
                "z (m)",
                &series,
            ),
        )?;
        written.push(cmp);
    }
    Ok(written)
}
