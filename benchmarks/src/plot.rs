//! Training curves as SVG (plotters' SVG backend only: no font rasteriser, no bitmaps).

use crate::error::BenchError;
use plotters::prelude::*;
use rat_policies::checkpoint::atomic_write;
use rat_policies::trainer::ProgressRow;
use std::path::Path;

/// Draws the mean episode return against RL steps, with a band of one standard deviation (over
/// the episodes of the statistics window), and writes it atomically to `path`. Updates before the
/// first finished episode have no point.
///
/// # Errors
/// [`BenchError::Plot`] if drawing fails, [`BenchError::Checkpoint`] (I/O) if writing fails.
pub fn write_curve_svg(path: &Path, rows: &[ProgressRow], title: &str) -> Result<(), BenchError> {
    let svg = curve_svg(rows, title).map_err(|message| BenchError::Plot {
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
