//! Sim-to-sim gap attribution: how much of the difference between a policy's figures on two
//! configurations (engine and robot spec) each difference between them explains.
//!
//! The configurations differ in [`Factor`]s: the engine, and the parts of the robot spec (timestep,
//! contact, servo, body). Every coalition of factors (those at the target's value, the others at
//! the source's) is one configuration, and the policy is evaluated on it from the same seeded noisy
//! starts as on the two ends. A factor's share of the gap is its Shapley value: its marginal effect
//! averaged over every order in which the factors can move from the source to the target
//! ([`shapley`]), computed per seed, so the shares of one seed sum exactly to that seed's gap
//! and the interval over seeds is a 95 % Student-t interval. Configurations that two coalitions
//! share (a factor equal on both ends) are evaluated once. Cost: `2^k` evaluations of `episodes`
//! episodes for `k` factors.
//!
//! ```
//! use rat_core::engine::EngineId;
//! use rat_core::spec::{EnvSpec, RobotSpec, TerrainSpec};
//! use rat_eval::attribute::{AttributionConfig, Factor, Side, attribute};
//! use rat_eval::policy::PolicySource;
//!
//! // The same engine at two timesteps: all of the gap must land on the timestep.
//! let from = Side { engine: EngineId::Rapier, robot: RobotSpec::shipped() };
//! let mut to = from.clone();
//! to.robot.simulation.timestep_s = 0.004;
//! let cfg = AttributionConfig {
//!     policy: PolicySource::trot(),
//!     from,
//!     to,
//!     terrain: TerrainSpec::named("flat")?,
//!     env: EnvSpec::shipped(),
//!     factors: Some(vec![Factor::Engine, Factor::Timestep]),
//!     episodes: 2,
//!     first_seed: 0,
//!     rl_steps: Some(10),
//!     threads: 2,
//! };
//! let a = attribute(&rat_eval::registry::builtin(), &cfg, &mut |_| {})?;
//! assert_eq!(a.share(Factor::Engine).unwrap().distance_m.mean, 0.0);
//! let t = a.share(Factor::Timestep).unwrap().distance_m.mean;
//! assert!((t - a.gap.distance_m.mean).abs() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod factor;
pub mod render;
pub mod sensitivity;
pub mod shapley;

pub use factor::{Factor, Side, own_preset};
pub use shapley::Interval;

use crate::error::EvalError;
use crate::evaluate::{EvalConfig, EvalEpisode, evaluate};
use crate::policy::PolicySource;
use rat_core::engine::{EngineId, Registry};
use rat_core::spec::{EnvSpec, Scene, TerrainSpec};
use serde::Serialize;
use std::time::Instant;

/// What to attribute.
#[derive(Debug, Clone)]
pub struct AttributionConfig {
    /// The policy (or the open-loop trot), evaluated in mean mode in its own env spec.
    pub policy: PolicySource,
    /// The source configuration (e.g. the engine the policy was trained on).
    pub from: Side,
    /// The target configuration.
    pub to: Side,
    /// The terrain.
    pub terrain: TerrainSpec,
    /// The trot's env spec (a policy file brings its own).
    pub env: EnvSpec,
    /// The factors to move, in this order in the report; `None`: every factor in which the two
    /// ends differ. A factor listed but equal on both ends gets a share of exactly 0.
    pub factors: Option<Vec<Factor>>,
    /// Seeded noisy starts per configuration (seeds `first_seed..first_seed + episodes`), 1 or
    /// more.
    pub episodes: usize,
    /// The first reset seed.
    pub first_seed: u64,
    /// RL steps per episode (`None`: the policy's env spec).
    pub rl_steps: Option<u32>,
    /// Worker threads per evaluation.
    pub threads: usize,
}

/// A policy's figures on one configuration, per seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluated {
    /// The engine.
    pub engine: EngineId,
    /// The factors at the target's value.
    pub moved: Vec<Factor>,
    /// Mean forward distance (m).
    pub mean_distance_m: f64,
    /// Fraction of episodes that crossed the finish line.
    pub pass_rate: f64,
    /// Fraction that fell.
    pub fall_rate: f64,
    /// Every episode's forward distance (m), in seed order.
    pub distances_m: Vec<f64>,
    /// Every episode's pass (1) or not (0), in seed order.
    pub passed: Vec<f64>,
}

/// The difference between two configurations' figures, or a factor's share of it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Delta {
    /// In forward distance (m): the mean over seeds and its 95 % interval.
    pub distance_m: Interval,
    /// In pass rate (fraction of episodes).
    pub pass_rate: Interval,
}

/// One factor's share of the gap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Share {
    /// The factor.
    pub factor: Factor,
    /// Its Shapley value in distance and pass rate, with intervals over seeds.
    #[serde(flatten)]
    pub delta: Delta,
    /// Its share of the mean distance gap (`None` when the gap is 0).
    pub fraction_of_distance_gap: Option<f64>,
}

impl std::ops::Deref for Share {
    type Target = Delta;
    fn deref(&self) -> &Delta {
        &self.delta
    }
}

/// The result of an attribution.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Attribution {
    /// The policy's label.
    pub policy: String,
    /// The terrain.
    pub terrain: String,
    /// The source engine.
    pub from: EngineId,
    /// The target engine.
    pub to: EngineId,
    /// The source's contact section after resolution (no `model`: the robot's own, e.g. the
    /// faithful twin's softness).
    pub from_contact: rat_core::spec::ContactSpec,
    /// The target's contact section after resolution.
    pub to_contact: rat_core::spec::ContactSpec,
    /// Episodes per configuration.
    pub episodes: usize,
    /// The first reset seed.
    pub first_seed: u64,
    /// The factors moved, in report order.
    pub factors: Vec<Factor>,
    /// Factors in which the two ends do not differ and that were not asked for (left out).
    pub equal: Vec<Factor>,
    /// The policy on the source configuration.
    pub source: Evaluated,
    /// The policy on the target configuration.
    pub target: Evaluated,
    /// Target minus source, per seed.
    pub gap: Delta,
    /// Every factor's share, in the order of `factors`.
    pub shares: Vec<Share>,
    /// Every coalition's evaluation (index = bit mask over `factors`).
    pub coalitions: Vec<Evaluated>,
    /// Distinct configurations evaluated (coalitions that give the same configuration share one).
    pub evaluations: usize,
    /// Episodes simulated.
    pub episodes_run: usize,
    /// Wall time (s).
    pub wall_seconds: f64,
}

impl Attribution {
    /// The share of `factor`, if it was moved.
    pub fn share(&self, factor: Factor) -> Option<&Share> {
        self.shares.iter().find(|s| s.factor == factor)
    }

    /// The sum of the shares' means minus the mean gap: 0 up to rounding (the shares of every
    /// seed sum to its gap).
    pub fn efficiency_residual_m(&self) -> f64 {
        self.shares.iter().map(|s| s.distance_m.mean).sum::<f64>() - self.gap.distance_m.mean
    }
}

/// The factors of `cfg`: those asked for, or every one in which the ends differ.
///
/// # Errors
/// [`EvalError::Config`] for a factor listed twice, none left, or more than
/// [`shapley::MAX_PLAYERS`].
pub fn factors_of(cfg: &AttributionConfig) -> Result<(Vec<Factor>, Vec<Factor>), EvalError> {
    let factors = match &cfg.factors {
        Some(f) => {
            for (i, x) in f.iter().enumerate() {
                if f[..i].contains(x) {
                    return Err(EvalError::Config {
                        field: "factors",
                        value: x.to_string(),
                        reason: "each factor at most once",
                    });
                }
            }
            f.clone()
        }
        None => Factor::ALL
            .into_iter()
            .filter(|f| f.differs(&cfg.from, &cfg.to))
            .collect(),
    };
    if factors.is_empty() {
        return Err(EvalError::Config {
            field: "factors",
            value: "none".into(),
            reason: "the two configurations are the same: nothing to attribute",
        });
    }
    if factors.len() > shapley::MAX_PLAYERS {
        return Err(EvalError::Config {
            field: "factors",
            value: factors.len().to_string(),
            reason: "at most 10 factors (2^k evaluations)",
        });
    }
    let equal = Factor::ALL
        .into_iter()
        .filter(|f| !factors.contains(f) && !f.differs(&cfg.from, &cfg.to))
        .collect();
    Ok((factors, equal))
}

/// Evaluates `policy` on one configuration.
///
/// # Errors
/// As [`evaluate`].
pub fn evaluate_side(
    registry: &Registry,
    cfg: &AttributionConfig,
    side: &Side,
) -> Result<Vec<EvalEpisode>, EvalError> {
    let ecfg = EvalConfig {
        engine: side.engine,
        scene: Scene {
            robot: side.robot.clone(),
            terrain: cfg.terrain.clone(),
        },
        env: cfg.env.clone(),
        episodes: cfg.episodes,
        first_seed: cfg.first_seed,
        rl_steps: cfg.rl_steps,
        threads: cfg.threads,
    };
    let mut rows = evaluate(registry, std::slice::from_ref(&cfg.policy), &ecfg)?;
    Ok(rows.remove(0).per_episode)
}

/// The figures of `eps`, episodes of `side` with the factors `moved` at the target's value.
fn evaluated(side: &Side, moved: Vec<Factor>, eps: &[EvalEpisode]) -> Evaluated {
    let n = eps.len() as f64;
    let distances_m: Vec<f64> = eps.iter().map(|e| e.distance_m).collect();
    let passed: Vec<f64> = eps.iter().map(|e| f64::from(u8::from(e.passed))).collect();
    Evaluated {
        engine: side.engine,
        moved,
        mean_distance_m: distances_m.iter().sum::<f64>() / n,
        pass_rate: passed.iter().sum::<f64>() / n,
        fall_rate: eps.iter().filter(|e| e.fell).count() as f64 / n,
        distances_m,
        passed,
    }
}

/// Shapley shares per seed of the metric `pick`, with their intervals over seeds.
fn shares_of(k: usize, coalitions: &[Evaluated], pick: fn(&Evaluated) -> &[f64]) -> Vec<Interval> {
    let seeds = pick(&coalitions[0]).len();
    let per_seed: Vec<Vec<f64>> = (0..seeds)
        .map(|s| {
            let values: Vec<f64> = coalitions.iter().map(|c| pick(c)[s]).collect();
            shapley::shapley(k, &values).expect("2^k coalitions for k <= MAX_PLAYERS")
        })
        .collect();
    (0..k)
        .map(|i| Interval::of(&per_seed.iter().map(|p| p[i]).collect::<Vec<_>>()))
        .collect()
}

fn gap_of(a: &[f64], b: &[f64]) -> Interval {
    Interval::of(&a.iter().zip(b).map(|(x, y)| y - x).collect::<Vec<_>>())
}

/// Runs the attribution on the [`resolved`](Side::resolved) ends (a rigid twin left to its
/// engine's contact gets that engine's preset, so "contact" is a factor of its own): evaluates
/// every coalition's configuration (each distinct one once, in
/// coalition order) and computes every factor's share. `progress` is called after each distinct
/// evaluation.
///
/// # Errors
/// [`EvalError::Config`] for zero episodes or bad factors (see [`factors_of`]); [`EvalError`] from
/// an engine that is not available or a configuration that does not compile (e.g. a body with
/// another body's servo gains) or fails.
pub fn attribute(
    registry: &Registry,
    cfg: &AttributionConfig,
    progress: &mut dyn FnMut(&Evaluated),
) -> Result<Attribution, EvalError> {
    crate::evaluate::check_episodes(cfg.episodes)?;
    let t0 = Instant::now();
    let resolved = AttributionConfig {
        from: cfg.from.resolved(),
        to: cfg.to.resolved(),
        ..cfg.clone()
    };
    let cfg = &resolved;
    let (factors, equal) = factors_of(cfg)?;
    registry.get(cfg.from.engine)?;
    registry.get(cfg.to.engine)?;
    let k = factors.len();
    let mut seen: Vec<(Side, Vec<EvalEpisode>)> = vec![];
    let mut coalitions = Vec::with_capacity(1 << k);
    for mask in 0..1usize << k {
        let side = Side::coalition(&cfg.from, &cfg.to, &factors, mask);
        let moved: Vec<Factor> = (0..k)
            .filter(|i| mask & (1 << i) != 0)
            .map(|i| factors[i])
            .collect();
        let eps = match seen.iter().find(|(s, _)| *s == side) {
            Some((_, eps)) => eps.clone(),
            None => {
                let eps = evaluate_side(registry, cfg, &side)?;
                progress(&evaluated(&side, moved.clone(), &eps));
                seen.push((side.clone(), eps.clone()));
                eps
            }
        };
        coalitions.push(evaluated(&side, moved, &eps));
    }
    let source = coalitions[0].clone();
    let target = coalitions[(1 << k) - 1].clone();
    let gap = Delta {
        distance_m: gap_of(&source.distances_m, &target.distances_m),
        pass_rate: gap_of(&source.passed, &target.passed),
    };
    let d = shares_of(k, &coalitions, |c| &c.distances_m);
    let p = shares_of(k, &coalitions, |c| &c.passed);
    let shares = factors
        .iter()
        .zip(d.into_iter().zip(p))
        .map(|(&factor, (distance_m, pass_rate))| Share {
            factor,
            delta: Delta {
                distance_m,
                pass_rate,
            },
            fraction_of_distance_gap: (gap.distance_m.mean != 0.0)
                .then(|| distance_m.mean / gap.distance_m.mean),
        })
        .collect();
    Ok(Attribution {
        policy: cfg.policy.label.clone(),
        terrain: cfg.terrain.name.clone(),
        from: cfg.from.engine,
        to: cfg.to.engine,
        from_contact: cfg.from.robot.contact,
        to_contact: cfg.to.robot.contact,
        episodes: cfg.episodes,
        first_seed: cfg.first_seed,
        factors,
        equal,
        source,
        target,
        gap,
        shares,
        evaluations: seen.len(),
        episodes_run: seen.len() * cfg.episodes,
        coalitions,
        wall_seconds: t0.elapsed().as_secs_f64(),
    })
}
