//! `rat-bench curves`: training runs aggregated over seeds, and the convergence table.

use super::print_json;
use crate::error::BenchError;
use clap::Args;
use rat_eval::curves::{convergence, load_series, write_chart};
use rat_eval::render::tables::convergence_markdown;
use std::path::PathBuf;

/// Aggregate training runs over seeds into one SVG chart (mean +- std per series) and print the
/// convergence table (steps to reach a fraction of the final value).
#[derive(Args, Debug)]
pub struct CurvesArgs {
    /// A series: `LABEL=DIR[,DIR...]`, one training directory per seed (repeatable).
    #[arg(long = "series", required = true)]
    pub series: Vec<String>,
    /// The step column of progress.csv (`rl_steps`, `physics_steps`, `wall_seconds`).
    #[arg(long, default_value = "rl_steps")]
    pub x: String,
    /// The metric column (`mean_return`, `mean_distance_m`, `pass_rate`, ...).
    #[arg(long, default_value = "mean_return")]
    pub y: String,
    /// Chart title.
    #[arg(long, default_value = "Training curves")]
    pub title: String,
    /// Y axis label (default: the column name).
    #[arg(long)]
    pub y_label: Option<String>,
    /// Fraction of the final value for the convergence table.
    #[arg(long, default_value_t = 0.9)]
    pub fraction: f64,
    /// Also report the steps at which each series first reaches this absolute value.
    #[arg(long)]
    pub target: Option<f64>,
    /// Output SVG.
    #[arg(long)]
    pub out: PathBuf,
    /// Print the convergence figures as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One `--series LABEL=DIR[,DIR...]` argument.
///
/// # Errors
/// [`BenchError::Argument`] without `=`, with an empty label or without directories.
pub fn parse_series_arg(arg: &str) -> Result<(String, Vec<PathBuf>), BenchError> {
    let bad = |m: &str| BenchError::Argument {
        arg: "--series",
        message: format!("`{arg}`: {m} (expected LABEL=DIR[,DIR...])"),
    };
    let (label, dirs) = arg.split_once('=').ok_or_else(|| bad("no `=`"))?;
    let dirs: Vec<PathBuf> = dirs
        .split(',')
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
        .collect();
    if label.is_empty() || dirs.is_empty() {
        return Err(bad("empty label or no directory"));
    }
    Ok((label.to_string(), dirs))
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments, unreadable or malformed `progress.csv` files, or an
/// unwritable chart.
pub fn run(a: CurvesArgs) -> Result<(), BenchError> {
    if !(a.fraction > 0.0 && a.fraction <= 1.0) {
        return Err(BenchError::Argument {
            arg: "--fraction",
            message: format!("{} is not in (0, 1]", a.fraction),
        });
    }
    let parsed = a
        .series
        .iter()
        .map(|s| parse_series_arg(s))
        .collect::<Result<Vec<_>, _>>()?;
    let aggs = load_series(&parsed, &a.x, &a.y)?;
    let x_label = a.x.replace('_', " ");
    write_chart(
        &a.out,
        &a.title,
        &x_label,
        a.y_label.as_deref().unwrap_or(&a.y),
        &aggs,
    )?;
    let conv: Vec<_> = aggs
        .iter()
        .map(|agg| convergence(agg, a.fraction, a.target))
        .collect();
    if a.json {
        print_json(&conv)?;
    } else {
        crate::output::out(&convergence_markdown(&conv, &x_label))?;
    }
    crate::output::note(&format!("chart written to {}", a.out.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_arguments() {
        assert!(parse_series_arg("planks=a,b").unwrap().1.len() == 2);
        assert!(parse_series_arg("planks").is_err());
        assert!(parse_series_arg("=a").is_err());
        assert!(parse_series_arg("planks=").is_err());
    }
}
