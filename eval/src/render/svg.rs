//! SVG charts: line charts with bands, heatmaps and the training curve (plotters' SVG backend
//! only: no font rasteriser, no bitmaps).

use crate::error::EvalError;
use plotters::prelude::*;
use rat_core::io::atomic_write;
use rat_policies::trainer::ProgressRow;
use std::path::Path;

/// Draws the mean episode return against RL steps, with a band of one standard deviation (over
/// the episodes of the statistics window), and writes it atomically to `path`. Updates before the
/// first finished episode have no point.
///
/// # Errors
/// [`EvalError::Plot`] if drawing fails, [`EvalError::Write`] if writing fails.
pub fn write_curve_svg(path: &Path, rows: &[ProgressRow], title: &str) -> Result<(), EvalError> {
    let svg = curve_svg(rows, title).map_err(|message| EvalError::Plot {
        path: path.to_path_buf(),
        message,
    })?;
    atomic_write(path, svg.as_bytes())?;
    Ok(())
}

/// The SVG text of the curve.
///
/// # Errors
/// The plotting library's message.
pub fn curve_svg(rows: &[ProgressRow], title: &str) -> Result<String, String> {
    let pts: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter_map(|r| {
            Some((
                r.rl_steps as f64,
                r.mean_return?,
                r.std_return.unwrap_or(0.0),
            ))
        })
        .collect();
    let x_max = rows.iter().map(|r| r.rl_steps as f64).fold(1.0, f64::max);
    let (mut y_min, mut y_max) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1 - p.2), hi.max(p.1 + p.2))
        });
    if !(y_min.is_finite() && y_max.is_finite()) {
        (y_min, y_max) = (0.0, 1.0);
    }
    let pad = ((y_max - y_min) * 0.05).max(1e-3);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (900, 540)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| e.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..x_max, (y_min - pad)..(y_max + pad))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("RL steps")
            .y_desc("episode return (mean ± std, last 100 episodes)")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .draw()
            .map_err(|x| e(&x))?;
        if !pts.is_empty() {
            let band: Vec<(f64, f64)> = pts
                .iter()
                .map(|p| (p.0, p.1 + p.2))
                .chain(pts.iter().rev().map(|p| (p.0, p.1 - p.2)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(band, BLUE.mix(0.2).filled())))
                .map_err(|x| e(&x))?;
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0, p.1)),
                    BLUE.stroke_width(2),
                ))
                .map_err(|x| e(&x))?
                .label("mean return")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|x| e(&x))?;
        }
        root.present().map_err(|x| e(&x))?;
    }
    Ok(out)
}

/// One line of a [`lines_svg`] chart, with an optional band (e.g. mean +- std).
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// `(x, y)` points in drawing order.
    pub points: Vec<(f64, f64)>,
    /// `(x, low, high)` of a shaded band, if any.
    pub band: Option<Vec<(f64, f64, f64)>>,
    /// Draw as a dashed line (e.g. a terrain profile or a reference).
    pub dashed: bool,
}

impl Series {
    /// A plain line.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            points,
            band: None,
            dashed: false,
        }
    }
}

/// Distinguishable colours for up to 8 series (cycled beyond).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn bounds(series: &[Series]) -> (f64, f64, f64, f64) {
    let mut b = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
            }
        }
        for &(x, lo, hi) in s.band.iter().flatten() {
            if x.is_finite() && lo.is_finite() && hi.is_finite() {
                b = (b.0.min(x), b.1.max(x), b.2.min(lo), b.3.max(hi));
            }
        }
    }
    if !(b.0.is_finite() && b.1.is_finite()) {
        b.0 = 0.0;
        b.1 = 1.0;
    }
    if !(b.2.is_finite() && b.3.is_finite()) {
        b.2 = 0.0;
        b.3 = 1.0;
    }
    let px = ((b.1 - b.0) * 0.03).max(1e-9);
    let py = ((b.3 - b.2) * 0.05).max(1e-6);
    (b.0 - px, b.1 + px, b.2 - py, b.3 + py)
}

/// An axis tick label: `150k` / `1.5M` for large values, otherwise at most 4 decimals with trailing
/// zeros dropped.
pub fn tick_label(v: &f64) -> String {
    let a = v.abs();
    if a >= 1e6 {
        format!("{}M", trim(format!("{:.2}", v / 1e6)))
    } else if a >= 1e4 {
        format!("{}k", trim(format!("{:.1}", v / 1e3)))
    } else {
        trim(format!("{v:.4}"))
    }
}

fn trim(s: String) -> String {
    if s.contains('.') {
        let t = s.trim_end_matches('0').trim_end_matches('.');
        if t == "-0" { "0".into() } else { t.to_string() }
    } else {
        s
    }
}

/// A line chart of several series (with optional bands) as SVG text.
///
/// # Errors
/// The plotting library's message.
pub fn lines_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<String, String> {
    let (x0, x1, y0, y1) = bounds(series);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (900, 540)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| e.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&tick_label)
            .y_label_formatter(&tick_label)
            .draw()
            .map_err(|x| e(&x))?;
        for (i, s) in series.iter().enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            if let Some(band) = &s.band {
                let poly: Vec<(f64, f64)> = band
                    .iter()
                    .map(|p| (p.0, p.2))
                    .chain(band.iter().rev().map(|p| (p.0, p.1)))
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.18).filled())))
                    .map_err(|x| e(&x))?;
            }
            let style = c.stroke_width(2);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                    .map_err(|x| e(&x))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            } else {
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(|x| e(&x))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
        }
        if !series.is_empty() {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|x| e(&x))?;
        }
        root.present().map_err(|x| e(&x))?;
    }
    Ok(out)
}

/// A heatmap of `values[row][col]` in `[0, 1]` (NaN cells left blank) with each value printed in
/// its cell, as SVG text.
///
/// # Errors
/// The plotting library's message.
pub fn heatmap_svg(
    title: &str,
    rows: &[String],
    cols: &[String],
    values: &[Vec<f64>],
    row_label: &str,
    col_label: &str,
) -> Result<String, String> {
    let (w, h) = (
        160 + 130 * cols.len().max(1) as u32,
        110 + 60 * rows.len().max(1) as u32,
    );
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (w, h)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| e.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        root.draw(&Text::new(title.to_string(), (16, 12), ("sans-serif", 18)))
            .map_err(|x| e(&x))?;
        root.draw(&Text::new(
            format!("{row_label} (rows) x {col_label} (columns)"),
            (16, 36),
            ("sans-serif", 13),
        ))
        .map_err(|x| e(&x))?;
        for (j, c) in cols.iter().enumerate() {
            root.draw(&Text::new(
                c.clone(),
                (170 + 130 * j as i32, 64),
                ("sans-serif", 14),
            ))
            .map_err(|x| e(&x))?;
        }
        for (i, r) in rows.iter().enumerate() {
            let y = 84 + 60 * i as i32;
            root.draw(&Text::new(r.clone(), (12, y + 22), ("sans-serif", 14)))
                .map_err(|x| e(&x))?;
            for j in 0..cols.len() {
                let v = values
                    .get(i)
                    .and_then(|row| row.get(j))
                    .copied()
                    .unwrap_or(f64::NAN);
                let x = 160 + 130 * j as i32;
                let fill = if v.is_finite() {
                    let t = v.clamp(0.0, 1.0);
                    RGBColor((255.0 * (1.0 - t)) as u8, (200.0 * t + 40.0) as u8, 80)
                } else {
                    RGBColor(235, 235, 235)
                };
                root.draw(&Rectangle::new([(x, y), (x + 124, y + 54)], fill.filled()))
                    .map_err(|x| e(&x))?;
                let label = if v.is_finite() {
                    format!("{v:.2}")
                } else {
                    "-".into()
                };
                root.draw(&Text::new(label, (x + 44, y + 20), ("sans-serif", 16)))
                    .map_err(|x| e(&x))?;
            }
        }
        root.present().map_err(|x| e(&x))?;
    }
    Ok(out)
}

/// Writes SVG text (or the drawing error it carries) atomically to `path`.
///
/// # Errors
/// [`EvalError::Plot`] for a drawing error, [`EvalError::Write`] for a write error.
pub fn write_svg(path: &Path, svg: Result<String, String>) -> Result<(), EvalError> {
    let svg = svg.map_err(|message| EvalError::Plot {
        path: path.to_path_buf(),
        message,
    })?;
    atomic_write(path, svg.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(k: u64, ret: Option<f64>) -> ProgressRow {
        ProgressRow {
            update: k,
            rl_steps: 2048 * (k + 1),
            physics_steps: 0,
            episodes: k,
            wall_seconds: 0.0,
            mean_return: ret,
            std_return: ret.map(|r| r * 0.1),
            mean_distance_m: None,
            mean_episode_length: None,
            pass_rate: None,
            policy_std: 1.0,
            policy_loss: 0.0,
            value_loss: 0.0,
            entropy_loss: 0.0,
            approx_kl: 0.0,
            clip_fraction: 0.0,
            explained_variance: None,
            grad_norm: 0.0,
            collect_seconds: 0.0,
            update_seconds: 0.0,
        }
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(&150000.0), "150k");
        assert_eq!(tick_label(&2_500_000.0), "2.5M");
        assert_eq!(tick_label(&20000.0), "20k");
        assert_eq!(tick_label(&0.055), "0.055");
        assert_eq!(tick_label(&-0.00001), "0");
        assert_eq!(tick_label(&3.0), "3");
    }

    #[test]
    fn generic_charts_render() {
        let s = Series {
            label: "a".into(),
            points: vec![(0.0, 1.0), (1.0, 2.0)],
            band: Some(vec![(0.0, 0.5, 1.5), (1.0, 1.5, 2.5)]),
            dashed: false,
        };
        let mut d = Series::line("b", vec![(0.0, 0.0), (1.0, 0.5)]);
        d.dashed = true;
        let svg = lines_svg("t", "x (s)", "y (m)", &[s, d]).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("<polygon") && svg.contains("x (s)"));
        let h = heatmap_svg(
            "pass rate",
            &["mujoco".into()],
            &["rapier".into(), "pybullet".into()],
            &[vec![0.5, f64::NAN]],
            "source",
            "target",
        )
        .unwrap();
        assert!(h.contains("0.50") && h.contains("pybullet"));
    }

    #[test]
    fn the_curve_is_an_svg_with_the_mean_line() {
        let rows: Vec<ProgressRow> = (0..5)
            .map(|k| row(k, if k == 0 { None } else { Some(10.0 * k as f64) }))
            .collect();
        let svg = curve_svg(&rows, "test").unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(
            svg.contains("<polyline") && svg.contains("#0000FF"),
            "the mean line"
        );
        assert!(svg.contains("<polygon"), "the std band");
        assert!(svg.contains("RL steps"));
        // No episode yet: axes only.
        let empty = curve_svg(&[row(0, None)], "none").unwrap();
        assert!(!empty.contains("#0000FF"));
    }
}
