//! Training curves of several runs aggregated over seeds (Fig. 8 of the paper), and the
//! convergence figure: RL steps to reach 90 % of the final return.
//!
//! Each series is a set of training directories (one per seed) of the same configuration. Their
//! `progress.csv` rows give a metric (any numeric column: `mean_return`, `mean_distance_m`,
//! `pass_rate`, ...) against a step column (`rl_steps` or `physics_steps`); rows whose metric is
//! empty (no finished episode yet) are skipped. The runs are linearly interpolated onto the step
//! grid of the series' first run, restricted to the range every run covers, and the series is their
//! mean and (population) standard deviation over seeds at each grid point.
//!
//! # Convergence
//!
//! The *final* value of a run is its last row (itself the mean over its last 100 episodes); the
//! final value of a series is the mean of its runs' final values. The steps to reach a fraction `f`
//! of it are the first grid point at which the seed-mean curve reaches `f * final` (`None` if it
//! never does); the same is reported per run on the run's own curve and own final value.
//!
//! Means and standard deviations are [`stats::mean_std`](crate::stats::mean_std) (population);
//! [`render::tables::convergence_markdown`](crate::render::tables::convergence_markdown) and
//! [`render::svg::lines_svg`](crate::render::svg::lines_svg) draw the results.

use crate::error::EvalError;
use crate::render::svg::{Series, lines_svg, write_svg};
use crate::stats::{mean, mean_std};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// `(step, value)` points of one column against another of a `progress.csv`.
///
/// # Errors
/// [`EvalError::Io`] if unreadable, [`EvalError::Csv`] for a missing column or a malformed value.
pub fn read_progress(path: &Path, x_col: &str, y_col: &str) -> Result<Vec<(f64, f64)>, EvalError> {
    let text = std::fs::read_to_string(path).map_err(|source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_progress(&text, x_col, y_col).map_err(|(line, message)| EvalError::Csv {
        path: path.to_path_buf(),
        line,
        message,
    })
}

/// [`read_progress`] on CSV text; errors as `(1-based line, message)`.
///
/// # Errors
/// A missing column or a value that is neither empty nor a number.
pub fn parse_progress(
    text: &str,
    x_col: &str,
    y_col: &str,
) -> Result<Vec<(f64, f64)>, (usize, String)> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or((1, "empty file".to_string()))?
        .split(',')
        .collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).ok_or((
            1,
            format!("no column `{name}` (columns: {})", header.join(", ")),
        ))
    };
    let (xi, yi) = (col(x_col)?, col(y_col)?);
    let mut out = vec![];
    for (k, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != header.len() {
            return Err((
                k + 2,
                format!("{} fields, the header has {}", f.len(), header.len()),
            ));
        }
        let num = |i: usize| -> Result<Option<f64>, (usize, String)> {
            if f[i].is_empty() {
                Ok(None)
            } else {
                f[i].parse::<f64>()
                    .map(Some)
                    .map_err(|e| (k + 2, format!("`{}` in column {}: {e}", f[i], header[i])))
            }
        };
        if let (Some(x), Some(y)) = (num(xi)?, num(yi)?) {
            out.push((x, y));
        }
    }
    Ok(out)
}

/// Linear interpolation of a curve sorted by `x` at `x` (clamped to its ends).
pub fn interpolate(curve: &[(f64, f64)], x: f64) -> f64 {
    match curve {
        [] => f64::NAN,
        [only] => only.1,
        _ => {
            if x <= curve[0].0 {
                return curve[0].1;
            }
            for w in curve.windows(2) {
                let ((x0, y0), (x1, y1)) = (w[0], w[1]);
                if x <= x1 {
                    let t = if x1 > x0 { (x - x0) / (x1 - x0) } else { 1.0 };
                    return y0 + t * (y1 - y0);
                }
            }
            curve[curve.len() - 1].1
        }
    }
}

/// A series aggregated over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Aggregate {
    /// Legend label.
    pub label: String,
    /// The runs (training directories).
    pub runs: Vec<PathBuf>,
    /// Grid of steps.
    pub x: Vec<f64>,
    /// Mean over runs at each grid point.
    pub mean: Vec<f64>,
    /// Standard deviation over runs at each grid point.
    pub std: Vec<f64>,
    /// Each run's final value (its last row).
    pub run_finals: Vec<f64>,
    /// Each run's own curve, as read.
    #[serde(skip)]
    pub run_curves: Vec<Vec<(f64, f64)>>,
}

impl Aggregate {
    /// Aggregates `curves` (one per run, each sorted by step) onto the first curve's grid within the
    /// range all of them cover. No curves, or an empty one, give an empty grid (a caller's error:
    /// [`load_series`] refuses runs without points).
    pub fn new(label: &str, runs: Vec<PathBuf>, curves: Vec<Vec<(f64, f64)>>) -> Aggregate {
        let lo = curves
            .iter()
            .filter_map(|c| c.first().map(|p| p.0))
            .fold(f64::NEG_INFINITY, f64::max);
        let hi = curves
            .iter()
            .filter_map(|c| c.last().map(|p| p.0))
            .fold(f64::INFINITY, f64::min);
        let x: Vec<f64> = match curves.first() {
            Some(first) if !curves.iter().any(|c| c.is_empty()) => first
                .iter()
                .map(|p| p.0)
                .filter(|&x| x >= lo && x <= hi)
                .collect(),
            _ => vec![],
        };
        let mut mean = Vec::with_capacity(x.len());
        let mut std = Vec::with_capacity(x.len());
        for &xi in &x {
            let v: Vec<f64> = curves.iter().map(|c| interpolate(c, xi)).collect();
            let (m, s) = mean_std(&v);
            mean.push(m);
            std.push(s);
        }
        let run_finals = curves
            .iter()
            .map(|c| c.last().map(|p| p.1).unwrap_or(f64::NAN))
            .collect();
        Aggregate {
            label: label.to_string(),
            runs,
            x,
            mean,
            std,
            run_finals,
            run_curves: curves,
        }
    }

    /// Mean of the runs' final values (NaN without runs).
    pub fn final_value(&self) -> f64 {
        mean(&self.run_finals)
    }

    /// The series for [`lines_svg`]: the mean line and a band of one standard deviation.
    pub fn series(&self) -> Series {
        Series {
            label: format!("{} (n = {})", self.label, self.runs.len()),
            points: self
                .x
                .iter()
                .copied()
                .zip(self.mean.iter().copied())
                .collect(),
            band: Some(
                self.x
                    .iter()
                    .zip(self.mean.iter().zip(&self.std))
                    .map(|(&x, (&m, &s))| (x, m - s, m + s))
                    .collect(),
            ),
            dashed: false,
        }
    }
}

/// The first `x` at which `curve` reaches `threshold`.
pub fn first_reaching(curve: &[(f64, f64)], threshold: f64) -> Option<f64> {
    curve.iter().find(|p| p.1 >= threshold).map(|p| p.0)
}

/// Convergence of one series.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Convergence {
    /// Series label.
    pub label: String,
    /// Runs.
    pub runs: usize,
    /// Fraction of the final value (0.9).
    pub fraction: f64,
    /// The seed-mean curve's first value.
    pub initial_value: f64,
    /// The final value (mean of the runs' last rows).
    pub final_value: f64,
    /// Standard deviation of the runs' final values.
    pub final_std: f64,
    /// Steps at which the seed-mean curve first reaches `fraction * final_value`.
    pub steps_to_fraction: Option<f64>,
    /// The same per run, on its own curve and final value.
    pub run_steps_to_fraction: Vec<Option<f64>>,
    /// The last step of the grid.
    pub last_step: f64,
    /// An absolute target value, if one was asked for.
    pub target: Option<f64>,
    /// Steps at which the seed-mean curve first reaches `target`.
    pub steps_to_target: Option<f64>,
    /// The same per run.
    pub run_steps_to_target: Vec<Option<f64>>,
}

/// The convergence figures of `agg` for `fraction` of the final value, and for an absolute
/// `target` value if given.
pub fn convergence(agg: &Aggregate, fraction: f64, target: Option<f64>) -> Convergence {
    let (f, final_std) = mean_std(&agg.run_finals);
    let mean_curve: Vec<(f64, f64)> = agg
        .x
        .iter()
        .copied()
        .zip(agg.mean.iter().copied())
        .collect();
    Convergence {
        label: agg.label.clone(),
        runs: agg.runs.len(),
        fraction,
        initial_value: agg.mean.first().copied().unwrap_or(f64::NAN),
        final_value: f,
        final_std,
        steps_to_fraction: first_reaching(&mean_curve, fraction * f),
        run_steps_to_fraction: agg
            .run_curves
            .iter()
            .zip(&agg.run_finals)
            .map(|(c, &rf)| first_reaching(c, fraction * rf))
            .collect(),
        last_step: agg.x.last().copied().unwrap_or(f64::NAN),
        target,
        steps_to_target: target.and_then(|t| first_reaching(&mean_curve, t)),
        run_steps_to_target: match target {
            Some(t) => agg
                .run_curves
                .iter()
                .map(|c| first_reaching(c, t))
                .collect(),
            None => vec![],
        },
    }
}

/// Reads every run of every series.
///
/// # Errors
/// As [`read_progress`]; [`EvalError::Csv`] for a run without a single point.
pub fn load_series(
    series: &[(String, Vec<PathBuf>)],
    x_col: &str,
    y_col: &str,
) -> Result<Vec<Aggregate>, EvalError> {
    series
        .iter()
        .map(|(label, dirs)| {
            let curves = dirs
                .iter()
                .map(|d| {
                    let p = d.join("progress.csv");
                    let c = read_progress(&p, x_col, y_col)?;
                    if c.is_empty() {
                        return Err(EvalError::Csv {
                            path: p,
                            line: 1,
                            message: format!("no row with both `{x_col}` and `{y_col}`"),
                        });
                    }
                    Ok(c)
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok(Aggregate::new(label, dirs.clone(), curves))
        })
        .collect()
}

/// Writes the chart of `aggs` to `path`.
///
/// # Errors
/// [`EvalError::Plot`] or [`EvalError::Write`].
pub fn write_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    aggs: &[Aggregate],
) -> Result<(), EvalError> {
    let series: Vec<Series> = aggs.iter().map(Aggregate::series).collect();
    write_svg(path, lines_svg(title, x_label, y_label, &series))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::tables::convergence_markdown as markdown;

    const CSV: &str =
        "update,rl_steps,mean_return,pass_rate\n0,100,,\n1,200,1.0,0\n2,300,3.0,0.5\n3,400,5.0,1\n";

    #[test]
    fn progress_columns_are_read_by_name_and_empty_rows_skipped() {
        let c = parse_progress(CSV, "rl_steps", "mean_return").unwrap();
        assert_eq!(c, vec![(200.0, 1.0), (300.0, 3.0), (400.0, 5.0)]);
        assert!(
            parse_progress(CSV, "rl_steps", "nope")
                .unwrap_err()
                .1
                .contains("no column")
        );
        let bad = CSV.replace("3.0", "x");
        assert_eq!(
            parse_progress(&bad, "rl_steps", "mean_return")
                .unwrap_err()
                .0,
            4
        );
        let short = format!("{CSV}4,500\n");
        assert_eq!(
            parse_progress(&short, "rl_steps", "mean_return")
                .unwrap_err()
                .0,
            6
        );
    }

    #[test]
    fn runs_are_averaged_on_the_common_grid() {
        let a = vec![(100.0, 0.0), (200.0, 2.0), (300.0, 4.0)];
        let b = vec![(150.0, 2.0), (250.0, 4.0), (350.0, 6.0)];
        let agg = Aggregate::new("x", vec!["a".into(), "b".into()], vec![a, b]);
        // The common range is [150, 300]: a's grid points 200 and 300.
        assert_eq!(agg.x, vec![200.0, 300.0]);
        // b at 200 is 3, at 300 is 5 (interpolated / clamped).
        assert_eq!(agg.mean, vec![2.5, 4.5]);
        assert_eq!(agg.std, vec![0.5, 0.5]);
        assert_eq!(agg.final_value(), 5.0);
        let c = convergence(&agg, 0.9, None);
        assert_eq!(c.steps_to_fraction, Some(300.0)); // 0.9 * 5 = 4.5 first reached at 300
        assert_eq!(c.run_steps_to_fraction, vec![Some(300.0), Some(350.0)]);
        assert!(
            markdown(&[c], "RL steps")
                .contains("| x | 2 | 2.50 | 5.00 +- 1.00 | 300 | 300, 350 |\n")
        );
        let t = convergence(&agg, 0.9, Some(3.0));
        assert_eq!(t.steps_to_target, Some(300.0)); // the mean is 2.5 at 200, 4.5 at 300
        assert_eq!(t.run_steps_to_target, vec![Some(300.0), Some(250.0)]);
        let md = markdown(&[t], "physics steps");
        assert!(md.contains("physics steps to reach 3.000"), "{md}");
        assert!(md.contains("| 300 | 300, 250 |\n"), "{md}");
        let never = convergence(&agg, 0.9, Some(10.0));
        assert!(markdown(&[never], "x").contains("not reached | not reached, not reached |"));
    }

    #[test]
    fn interpolation_and_thresholds() {
        let c = [(0.0, 0.0), (10.0, 10.0)];
        assert_eq!(interpolate(&c, 5.0), 5.0);
        assert_eq!(interpolate(&c, -1.0), 0.0);
        assert_eq!(interpolate(&c, 11.0), 10.0);
        assert_eq!(first_reaching(&c, 10.0), Some(10.0));
        assert_eq!(first_reaching(&c, 11.0), None);
        let none = Aggregate::new("none", vec![], vec![]);
        assert!(none.x.is_empty() && none.final_value().is_nan());
    }

    #[test]
    fn the_chart_has_a_band_per_series() {
        let agg = Aggregate::new(
            "planks",
            vec!["a".into()],
            vec![vec![(0.0, 1.0), (1.0, 2.0)]],
        );
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.svg");
        write_chart(&p, "t", "RL steps", "return", &[agg]).unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        assert!(svg.contains("<polygon") && svg.contains("planks (n = 1)"));
    }
}
