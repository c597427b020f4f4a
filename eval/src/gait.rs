//! Gait traces: the foot end-point figures of the paper (Fig. 9 and 10) for one episode of each
//! policy, learned against the trot.
//!
//! One deterministic episode per policy ([`run_episode`], seed `seed` with the evaluation start
//! noise) is traced at every physics step. From the trace:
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
//! The window is the obstacle crossing ([`crossing`](crate::crossing::crossing)): from
//! 0.5 s before the first foot touched an obstacle to 0.5 s after the last touch, or the whole
//! episode without obstacle contacts. [`render::gait`](crate::render::gait) draws the figures.

use crate::crossing::{feet_in_world, gait_start_s};
use crate::error::EvalError;
use crate::evaluate::{EvalEpisode, episode_scene, run_episode};
use crate::policy::PolicySource;
use crate::posture::{PostureFigures, PostureRecorder};
use rat_core::engine::{EngineId, Registry};
use rat_core::env::foot_in_hip_plane;
use rat_core::leg::Leg;
use rat_core::spec::{EnvSpec, Scene};
use serde::Serialize;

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
    /// Clearance and posture over the whole episode from the second gait cycle on (not only the
    /// window); `None` for an episode shorter than that.
    pub posture: Option<PostureFigures>,
}

/// Runs and traces one episode of `policy` (in its env spec; the trot in `trot_env`) on `scene`
/// with the engine `engine` of `registry`.
///
/// # Errors
/// [`EvalError`] from the registry, engine, env or policy.
pub fn trace_policy(
    registry: &Registry,
    engine: EngineId,
    scene: &Scene,
    trot_env: &EnvSpec,
    policy: &PolicySource,
    label: &str,
    seed: u64,
) -> Result<GaitTrace, EvalError> {
    let scene = episode_scene(scene, policy.env_spec(trot_env), None)?;
    let mut env = registry.compile(engine, &scene)?.env()?;
    env.add_observer(PostureRecorder::new(&scene));
    let episode = run_episode(&mut env, policy, seed)?;
    let posture = env
        .remove_observer::<PostureRecorder>()
        .map(|r| r.figures())
        .transpose()?
        .flatten();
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
        let m = mapper.map(k, [1.0; 4])?;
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
        posture,
    })
}
