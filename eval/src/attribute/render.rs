//! The attribution as Markdown, a waterfall chart (SVG) and JSON.

use super::sensitivity::SweepPoint;
use super::{Attribution, Interval};
use crate::error::EvalError;
use crate::render::create_dir;
use rat_core::io::atomic_write;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// An attribution and, if run, the target's sensitivity sweep: the content of `attribution.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttributionReport {
    /// The attribution.
    pub attribution: Attribution,
    /// The one-parameter-at-a-time sweep of the target, if run.
    pub sweep: Option<Vec<SweepPoint>>,
}

fn interval(i: &Interval, digits: usize) -> String {
    match (i.low, i.high) {
        (Some(l), Some(h)) => format!("{:+.digits$} [{l:+.digits$}, {h:+.digits$}]", i.mean),
        _ => format!("{:+.digits$}", i.mean),
    }
}

impl AttributionReport {
    /// The report as Markdown: the two ends, the gap, each factor's share, every coalition and
    /// the sweep.
    pub fn markdown(&self) -> String {
        let a = &self.attribution;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Gap attribution: {} on {}, {} -> {}\n",
            a.policy, a.terrain, a.from, a.to
        );
        let _ = writeln!(
            s,
            "{} seeded noisy starts per configuration (seeds {}..{}); {} distinct configurations evaluated, {} episodes, {:.0} s.\n",
            a.episodes,
            a.first_seed,
            a.first_seed + a.episodes as u64 - 1,
            a.evaluations,
            a.episodes_run,
            a.wall_seconds
        );
        let _ = writeln!(
            s,
            "| configuration | distance (m) | pass | fall |\n|---|---:|---:|---:|\n| source ({}) | {:.3} | {:.2} | {:.2} |\n| target ({}) | {:.3} | {:.2} | {:.2} |\n",
            a.from,
            a.source.mean_distance_m,
            a.source.pass_rate,
            a.source.fall_rate,
            a.to,
            a.target.mean_distance_m,
            a.target.pass_rate,
            a.target.fall_rate
        );
        let contact = |c: &rat_core::spec::ContactSpec| match &c.model {
            Some(rat_core::spec::ContactModel::Preset(p)) => format!("the {} preset", p.name()),
            Some(rat_core::spec::ContactModel::Explicit(p)) => format!("explicit {p:?}"),
            None => "the robot's own (faithful twin: its contact softness on every engine)".into(),
        };
        let _ = writeln!(
            s,
            "Contact model: source {}, target {}.\n",
            contact(&a.from_contact),
            contact(&a.to_contact)
        );
        let _ = writeln!(
            s,
            "Gap (target - source, mean [95 % interval over seeds]): distance {} m, pass rate {}.\n",
            interval(&a.gap.distance_m, 3),
            interval(&a.gap.pass_rate, 2)
        );
        let _ = writeln!(
            s,
            "| factor | share of distance (m) | of the gap | share of pass rate |\n|---|---:|---:|---:|"
        );
        for sh in &a.shares {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                sh.factor,
                interval(&sh.distance_m, 3),
                sh.fraction_of_distance_gap
                    .map(|f| format!("{:.0} %", 100.0 * f))
                    .unwrap_or_else(|| "-".into()),
                interval(&sh.pass_rate, 2)
            );
        }
        let _ = writeln!(
            s,
            "\nShapley values over every order of the factors, per seed (the shares of each seed sum to its gap; residual of the means {:.1e} m).",
            a.efficiency_residual_m()
        );
        if !a.equal.is_empty() {
            let names: Vec<_> = a.equal.iter().map(|f| f.name()).collect();
            let _ = writeln!(s, "Equal on both ends, left out: {}.", names.join(", "));
        }
        let _ = writeln!(
            s,
            "\n## Every coalition\n\n| factors at the target's value | engine | distance (m) | pass | fall |\n|---|---|---:|---:|---:|"
        );
        for c in &a.coalitions {
            let moved: Vec<_> = c.moved.iter().map(|f| f.name()).collect();
            let moved = if moved.is_empty() {
                "(none: source)".to_string()
            } else {
                moved.join(", ")
            };
            let _ = writeln!(
                s,
                "| {moved} | {} | {:.3} | {:.2} | {:.2} |",
                c.engine, c.mean_distance_m, c.pass_rate, c.fall_rate
            );
        }
        if let Some(sweep) = &self.sweep {
            let _ = writeln!(
                s,
                "\n## Sensitivity of the target ({})\n\nOne parameter at a time, scaled on the target configuration; retention = distance over the source's {:.3} m.\n\n| parameter | scale | distance (m) | pass | retention |\n|---|---:|---:|---:|---:|",
                a.to, a.source.mean_distance_m
            );
            for p in sweep {
                let _ = writeln!(
                    s,
                    "| {} | {} | {:.3} | {:.2} | {} |",
                    p.knob,
                    p.scale,
                    p.mean_distance_m,
                    p.pass_rate,
                    p.retention
                        .map(|r| format!("{:.0} %", 100.0 * r))
                        .unwrap_or_else(|| "-".into())
                );
            }
        }
        s
    }

    /// Writes `attribution.md`, `attribution.json` and `waterfall.svg` into `dir` (atomically).
    ///
    /// # Errors
    /// [`EvalError::Io`] when `dir` cannot be created, [`EvalError::Write`] for a file.
    pub fn write(&self, dir: &Path) -> Result<(), EvalError> {
        create_dir(dir)?;
        let json = serde_json::to_string_pretty(self).map_err(|e| EvalError::Io {
            path: dir.join("attribution.json"),
            source: std::io::Error::other(e),
        })?;
        atomic_write(&dir.join("attribution.json"), json.as_bytes())?;
        atomic_write(&dir.join("attribution.md"), self.markdown().as_bytes())?;
        atomic_write(
            &dir.join("waterfall.svg"),
            waterfall_svg(&self.attribution).as_bytes(),
        )?;
        Ok(())
    }
}

/// The waterfall chart of the distance gap: the source's mean distance, each factor's share as a
/// step (up green, down red, with its 95 % interval as a whisker), the target's mean distance.
pub fn waterfall_svg(a: &Attribution) -> String {
    let (w, h) = (640.0, 360.0);
    let (left, right, top, bottom) = (70.0, 20.0, 40.0, 70.0);
    let bars = a.shares.len() + 2;
    let mut level = a.source.mean_distance_m;
    let mut steps = vec![];
    for sh in &a.shares {
        let next = level + sh.distance_m.mean;
        steps.push((sh, level, next));
        level = next;
    }
    let mut lo = 0f64.min(a.target.mean_distance_m);
    let mut hi = a.source.mean_distance_m.max(a.target.mean_distance_m);
    for (sh, from, to) in &steps {
        let base = from.min(*to)
            - (sh.distance_m.mean - sh.distance_m.low.unwrap_or(sh.distance_m.mean)).abs();
        let top_ = from.max(*to)
            + (sh.distance_m.high.unwrap_or(sh.distance_m.mean) - sh.distance_m.mean).abs();
        lo = lo.min(base);
        hi = hi.max(top_);
    }
    if hi - lo < 1e-9 {
        hi = lo + 1.0;
    }
    let pad = 0.05 * (hi - lo);
    let (lo, hi) = (lo - pad, hi + pad);
    let y = |v: f64| top + (h - top - bottom) * (hi - v) / (hi - lo);
    let slot = (w - left - right) / bars as f64;
    let bw = slot * 0.6;
    let x = |i: usize| left + slot * i as f64 + (slot - bw) / 2.0;
    let mut s = String::new();
    let _ = write!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"##
    );
    let _ = write!(s, r##"<rect width="{w}" height="{h}" fill="white"/>"##);
    let _ = write!(
        s,
        r##"<text x="{}" y="22" text-anchor="middle" font-size="14">{} on {}: distance {} -&gt; {} (m)</text>"##,
        w / 2.0,
        a.policy,
        a.terrain,
        a.from,
        a.to
    );
    // Axis with ticks.
    let _ = write!(
        s,
        r##"<line x1="{left}" y1="{top}" x2="{left}" y2="{}" stroke="black"/>"##,
        h - bottom
    );
    for t in 0..=5 {
        let v = lo + (hi - lo) * t as f64 / 5.0;
        let _ = write!(
            s,
            r##"<line x1="{}" y1="{yy:.1}" x2="{}" y2="{yy:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{v:.2}</text>"##,
            left,
            w - right,
            left - 6.0,
            y(v) + 4.0,
            yy = y(v)
        );
    }
    let zero = y(0.0_f64.clamp(lo, hi));
    let label = |s: &mut String, i: usize, text: &str| {
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{}" text-anchor="middle">{text}</text>"##,
            x(i) + bw / 2.0,
            h - bottom + 18.0
        );
    };
    let end_bar = |s: &mut String, i: usize, v: f64, text: &str| {
        let _ = write!(
            s,
            r##"<rect x="{:.1}" y="{:.1}" width="{bw:.1}" height="{:.1}" fill="#4a6fa5"/>"##,
            x(i),
            y(v).min(zero),
            (zero - y(v)).abs()
        );
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">{v:.3}</text>"##,
            x(i) + bw / 2.0,
            y(v).min(zero) - 4.0
        );
        label(s, i, text);
    };
    end_bar(
        &mut s,
        0,
        a.source.mean_distance_m,
        &format!("{} (source)", a.from),
    );
    for (i, (sh, from, to)) in steps.iter().enumerate() {
        let colour = if to >= from { "#3a9a4a" } else { "#c8453a" };
        let (y0, y1) = (y(*from), y(*to));
        let _ = write!(
            s,
            r##"<rect x="{:.1}" y="{:.1}" width="{bw:.1}" height="{:.1}" fill="{colour}"/>"##,
            x(i + 1),
            y0.min(y1),
            (y0 - y1).abs().max(0.5)
        );
        if let (Some(l), Some(hh)) = (sh.distance_m.low, sh.distance_m.high) {
            let cx = x(i + 1) + bw / 2.0;
            let (a_, b_) = (y(from + l), y(from + hh));
            let _ = write!(
                s,
                r##"<line x1="{cx:.1}" y1="{a_:.1}" x2="{cx:.1}" y2="{b_:.1}" stroke="black"/><line x1="{:.1}" y1="{a_:.1}" x2="{:.1}" y2="{a_:.1}" stroke="black"/><line x1="{:.1}" y1="{b_:.1}" x2="{:.1}" y2="{b_:.1}" stroke="black"/>"##,
                cx - 4.0,
                cx + 4.0,
                cx - 4.0,
                cx + 4.0
            );
        }
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">{:+.3}</text>"##,
            x(i + 1) + bw / 2.0,
            y0.min(y1) - 4.0,
            sh.distance_m.mean
        );
        label(&mut s, i + 1, sh.factor.name());
    }
    end_bar(
        &mut s,
        bars - 1,
        a.target.mean_distance_m,
        &format!("{} (target)", a.to),
    );
    s.push_str("</svg>\n");
    s
}
