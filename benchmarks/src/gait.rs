//! `rat-bench gait`: the foot end-point figures of the paper (Fig. 9 and 10) for one episode of each
//! policy, learned against the trot.
//!
//! One deterministic episode per policy ([`evaluate::run_episode`](crate::evaluate::run_episode),
//! seed `--seed` with the evaluation start noise) is traced at every physics step. From the trace:
//!
//! - **world figure** (`<label>_feet_world.svg`, Fig. 9): the end points of the left front (LF) and
//!   left hind (LH) feet in the world's `x`-`z` plane, with the terrain profile along the walk
//!   ([`TerrainSpec::profile`](rat_core::spec::TerrainSpec::profile) at `y = 0`), over the window
//!   below;
//! - **hip figure** (`<label>_feet_hip.svg`, Fig. 10): the same end points in each hip's leg plane
//!   ([`foot_in_hip_plane`], `x` forward, `z` up, from the measured joint angles), with the
//!   predefined curve (`a = 1`, the commanded foot targets over one gait cycle) dashed;
//! - **comparison** (`feet_world_compare.svg`): the LF end point of every policy in the world plane
//!   over the terrain profile;
//! - `<label>_trace.csv`: the traced samples the figures are drawn from.
//!
//! The window is the obstacle crossing ([`evaluate::crossing`](crate::evaluate::crossing)): from
//! 0.5 s before the first foot touched an obstacle to 0.5 s after the last touch, or the whole
//! episode without obstacle contacts.

use crate::backends::BackendKind;
use crate::error::BenchError;
use crate::evaluate::{
    EvalEpisode, EvalPolicy, episode_scene, feet_in_world, gait_start_s, run_episode,
};
use crate::plot::{Series, lines_svg, write_svg};
use crate::with_backend;
use rat_core::env::foot_in_hip_plane;
use rat_core::leg::Leg;
use rat_core::spec::Scene;
use rat_policies::checkpoint::atomic_write;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Margin of the figure window around the obstacle contacts (s).
pub const WINDOW_MARGIN_S: f64 = 0.5;

/// One traced physics step, reduced to what the figures need.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GaitSample {
    /// Time since the gait started (s).
    pub t_s: f64,
    /// IMU position along the walk (m).
    pub body_x_m: f64,
    /// Terrain height under the IMU (m).
    pub terrain_under_body_m: f64,
    /// Foot end points in the world `x`-`z` plane, LF, RF, LH, RH (m).
    pub feet_world_m: [[f64; 2]; 4],
    /// Foot end points in each hip's leg plane (`x` forward, `z` up), LF, RF, LH, RH (m).
    pub feet_hip_m: [[f64; 2]; 4],
    /// Foot contacts, LF, RF, LH, RH.
    pub contacts: [bool; 4],
    /// The action in effect (radius ratios, LF, RF, LH, RH).
    pub action: [f64; 4],
}

/// The traced episode of one policy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GaitTrace {
    /// Short label used in file names and legends.
    pub label: String,
    /// The episode's outcome.
    pub episode: EvalEpisode,
    /// Samples inside the figure window.
    pub samples: Vec<GaitSample>,
    /// The predefined curve (`a = 1`) in the hip frames of LF and LH over one cycle (m).
    pub reference_hip_m: [Vec<(f64, f64)>; 2],
    /// Terrain profile over the window's `x` range (m).
    pub profile_m: Vec<(f64, f64)>,
}

/// Runs and traces one episode of `policy` on `terrain`.
///
/// # Errors
/// [`BenchError`] from the backend, env or policy.
pub fn trace_policy(
    backend: BackendKind,
    terrain: &str,
    policy: &EvalPolicy,
    label: &str,
    seed: u64,
) -> Result<GaitTrace, BenchError> {
    let scene = episode_scene(&Scene::shipped(terrain)?, policy, None)?;
    with_backend!(backend, &scene, |b| {
        let (episode, env) = run_episode(b, &scene, policy, seed)?;
        let trace = env.trace().unwrap_or(&[]);
        let gait_start = gait_start_s(trace);
        let (t0, t1) = match episode.crossing {
            Some(c) => (
                c.first_touch_s - WINDOW_MARGIN_S,
                c.last_touch_s + WINDOW_MARGIN_S,
            ),
            None => (f64::NEG_INFINITY, f64::INFINITY),
        };
        let model = env.model();
        let samples: Vec<GaitSample> = trace
            .iter()
            .filter(|s| s.rl_step > 0)
            .filter_map(|s| {
                let t = s.sim_time_s - gait_start;
                if t < t0 || t > t1 {
                    return None;
                }
                let w = feet_in_world(model, s);
                let hip = Leg::ALL.map(|l| {
                    let p = foot_in_hip_plane(model, &s.joint_positions, l);
                    [p.x, p.z]
                });
                Some(GaitSample {
                    t_s: t,
                    body_x_m: s.body_position_m.x,
                    terrain_under_body_m: scene
                        .terrain()
                        .height_at(s.body_position_m.x, s.body_position_m.y),
                    feet_world_m: w.map(|f| [f.x, f.z]),
                    feet_hip_m: hip,
                    contacts: s.foot_contacts.unwrap_or([false; 4]),
                    action: [s.action[0], s.action[1], s.action[2], s.action[3]],
                })
            })
            .collect();
        let mapper = env.mapper();
        let cycle = u64::from(mapper.cluster().steps_per_cycle());
        let mut reference: [Vec<(f64, f64)>; 2] = [vec![], vec![]];
        for k in 0..=cycle {
            let m = mapper.map(k, [1.0; 4]).map_err(|e| BenchError::Argument {
                arg: "--policy",
                message: format!("the predefined curve does not map: {e}"),
            })?;
            reference[0].push((m.feet[Leg::LF.index()].x, m.feet[Leg::LF.index()].z));
            reference[1].push((m.feet[Leg::LH.index()].x, m.feet[Leg::LH.index()].z));
        }
        let (x0, x1) = samples
            .iter()
            .flat_map(|s| s.feet_world_m.iter().map(|f| f[0]))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
        let profile_m = if x0.is_finite() {
            scene.terrain().profile(x0 - 0.02, x1 + 0.02, 0.0, 800)
        } else {
            vec![]
        };
        Ok(GaitTrace {
            label: label.to_string(),
            episode,
            samples,
            reference_hip_m: reference,
            profile_m,
        })
    })
}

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
/// [`BenchError::Io`] if `dir` cannot be created, [`BenchError::Plot`] or an I/O error for a file.
pub fn write_figures(
    dir: &Path,
    terrain: &str,
    traces: &[GaitTrace],
) -> Result<Vec<PathBuf>, BenchError> {
    std::fs::create_dir_all(dir).map_err(|source| BenchError::Io {
        path: dir.display().to_string(),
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
