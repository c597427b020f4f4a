//! The progress row of an update: statistics of the episode window and of the update.

use crate::ppo::UpdateStats;
use crate::state::{Counters, EpisodeRecord, ProgressRow};
use std::collections::VecDeque;

/// The row after an update: `counters` and `wall_seconds` (s) of the run so far, the mean, spread,
/// distance, length and pass rate of the `recent` episodes (`None` when there are none), the
/// policy's mean standard deviation after the update, the update's statistics `s`, and the
/// collection's and update's wall-clock times (s).
pub(super) fn row(
    recent: &VecDeque<EpisodeRecord>,
    counters: Counters,
    wall_seconds: f64,
    policy_std: f64,
    s: &UpdateStats,
    collect_seconds: f64,
    update_seconds: f64,
) -> ProgressRow {
    let eps: Vec<&EpisodeRecord> = recent.iter().collect();
    let k = eps.len() as f64;
    let mean = |f: &dyn Fn(&EpisodeRecord) -> f64| {
        if eps.is_empty() {
            None
        } else {
            Some(eps.iter().map(|e| f(e)).sum::<f64>() / k)
        }
    };
    let mean_return = mean(&|e| e.episode_return);
    let std_return = mean_return.map(|m| {
        (eps.iter()
            .map(|e| (e.episode_return - m).powi(2))
            .sum::<f64>()
            / k)
            .sqrt()
    });
    ProgressRow {
        update: counters.updates,
        rl_steps: counters.rl_steps,
        physics_steps: counters.physics_steps,
        episodes: counters.episodes,
        wall_seconds,
        mean_return,
        std_return,
        mean_distance_m: mean(&|e| e.distance_m),
        mean_episode_length: mean(&|e| e.length as f64),
        pass_rate: mean(&|e| f64::from(u8::from(e.passed))),
        policy_std,
        policy_loss: s.policy_loss,
        value_loss: s.value_loss,
        entropy_loss: s.entropy_loss,
        approx_kl: s.approx_kl,
        clip_fraction: s.clip_fraction,
        explained_variance: Some(s.explained_variance).filter(|v| v.is_finite()),
        grad_norm: s.grad_norm,
        collect_seconds,
        update_seconds,
    }
}
