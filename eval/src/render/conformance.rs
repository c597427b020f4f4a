//! The conformance report as Markdown, JSON and SVG ([`conformance`](crate::conformance)).

use crate::conformance::ConformanceReport;
use crate::error::EvalError;
use crate::render::svg::{Series, lines_svg, write_svg};
use crate::render::{create_dir, fmt_opt};
use rat_core::io::atomic_write;
use std::path::Path;

/// The Markdown report.
pub fn markdown(r: &ConformanceReport) -> String {
    let mut s = String::from(
        "# Physics conformance\n\nCanonical scenes built from the same specs on every engine and compared with their analytic answers; the rat twin's servo and standing behaviour.\n\n## Scenes against analytic answers\n\n| engine | scene | quantity | analytic | measured | relative error |\n|---|---|---|---:|---:|---:|\n",
    );
    for e in &r.engines {
        comparison_rows(&mut s, e.backend, &e.comparisons);
    }
    contact_section(&mut s, r);
    s.push_str("\n## Energy drift of a frictionless pendulum (10 s, 1 rad release) against timestep\n\n| engine | timestep (s) | max drift (|dE| / m g L) | period error | steps/s (CPU) |\n|---|---:|---:|---:|---:|\n");
    for e in &r.engines {
        for d in &e.drift {
            s.push_str(&format!(
                "| {} | {} | {:.2e} | {} | {:.0} |\n",
                e.backend,
                d.timestep_s,
                d.energy_drift,
                d.period_relative_error
                    .map(|x| format!("{:+.3} %", 100.0 * x))
                    .unwrap_or_else(|| "-".into()),
                d.steps_per_second
            ));
        }
    }
    s.push_str("\n## The twin's servo (LF knee; faithful twin: LF reel m2; 0.3 rad step, free flight) and standing\n\n| engine | rise time (ms) | overshoot | settling (ms) | steady error (mrad) | standing height (m) | settling (s) | final speed (mm/s) |\n|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for e in &r.engines {
        let st = &e.servo_step;
        s.push_str(&format!(
            "| {} | {} | {:.1} % | {} | {:.2} | {:.4} | {:.2} | {:.2} |\n",
            e.backend,
            fmt_opt(st.rise_time_s.map(|x| 1e3 * x), 1),
            100.0 * st.overshoot,
            fmt_opt(st.settling_time_s.map(|x| 1e3 * x), 0),
            1e3 * st.steady_error_rad,
            e.standing.height_m,
            e.standing.settling_time_s,
            1e3 * e.standing.final_speed_mps
        ));
    }
    s
}

/// One table row per comparison of `backend` with its analytic answer.
fn comparison_rows(
    s: &mut String,
    backend: rat_core::engine::EngineId,
    comparisons: &[rat_core::canonical::SceneComparison],
) {
    for c in comparisons {
        s.push_str(&format!(
            "| {} | {} | {} | {:.5} | {:.5} | {:+.2} % |\n",
            backend,
            c.scene,
            c.quantity,
            c.analytic,
            c.measured,
            100.0 * c.relative_error
        ));
    }
}

/// The contact scenes: each engine against the analytic answers, then the engines' spread.
fn contact_section(s: &mut String, r: &ConformanceReport) {
    if r.engines.iter().all(|e| e.contact.is_empty()) {
        return;
    }
    s.push_str("\n## Contact scenes against analytic answers (30 Hz spring-damper, dt 2 ms, each engine's calibrated mapping)\n\n| engine | scene | quantity | analytic | measured | relative error |\n|---|---|---|---:|---:|---:|\n");
    for e in &r.engines {
        comparison_rows(s, e.backend, &e.contact);
    }
    s.push_str("\nSpread between the engines: `(max - min) / |analytic|` of the measured values (for the sticking box, whose answer is 0, `max - min` of the slip per frictionless slide).\n\n| scene | spread |\n|---|---:|\n");
    let first = r.engines.iter().find(|e| !e.contact.is_empty());
    for (k, c) in first.map_or(&[][..], |e| &e.contact[..]).iter().enumerate() {
        let vals: Vec<f64> = r
            .engines
            .iter()
            .filter_map(|e| e.contact.get(k).map(|c| c.measured))
            .collect();
        let (lo, hi) = vals
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let scale = if c.analytic == 0.0 {
            1.0
        } else {
            c.analytic.abs()
        };
        s.push_str(&format!(
            "| {} | {:.2} % |\n",
            c.scene,
            100.0 * (hi - lo) / scale
        ));
    }
}

/// Writes `report.md`, `report.json` and `energy_drift.svg` into `out`.
///
/// # Errors
/// [`EvalError::Io`] if `out` cannot be created, [`EvalError::Write`] or [`EvalError::Plot`] for
/// a file.
pub fn write(out: &Path, r: &ConformanceReport) -> Result<(), EvalError> {
    create_dir(out)?;
    atomic_write(
        &out.join("report.json"),
        serde_json::to_string_pretty(r)
            .expect("the report serialises (plain numbers and strings)")
            .as_bytes(),
    )?;
    atomic_write(&out.join("report.md"), markdown(r).as_bytes())?;
    let drift: Vec<Series> = r
        .engines
        .iter()
        .map(|e| {
            Series::line(
                e.backend.name(),
                e.drift
                    .iter()
                    .map(|d| (d.timestep_s.log10(), d.energy_drift.max(1e-16).log10()))
                    .collect(),
            )
        })
        .collect();
    write_svg(
        &out.join("energy_drift.svg"),
        lines_svg(
            "Frictionless pendulum: energy drift against timestep",
            "log10 timestep (s)",
            "log10 max |dE| / (m g L)",
            &drift,
        ),
    )?;
    let speed: Vec<Series> = r
        .engines
        .iter()
        .map(|e| {
            Series::line(
                e.backend.name(),
                e.drift
                    .iter()
                    .map(|d| {
                        (
                            d.steps_per_second.log10(),
                            d.energy_drift.max(1e-16).log10(),
                        )
                    })
                    .collect(),
            )
        })
        .collect();
    write_svg(
        &out.join("accuracy_vs_speed.svg"),
        lines_svg(
            "Accuracy against speed (pendulum, 4 timesteps)",
            "log10 steps per CPU second",
            "log10 max |dE| / (m g L)",
            &speed,
        ),
    )?;
    Ok(())
}
