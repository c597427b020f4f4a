//! The PPO update (Schulman et al. 2017) on a filled [`RolloutBuffer`].
//!
//! For `n_epochs` passes, the buffer's indices are shuffled (stream
//! [`STREAM_SHUFFLE`](crate::rng::STREAM_SHUFFLE)) and cut into minibatches of `batch_size` (the
//! last one may be smaller, as in SB3). On each minibatch of `M` transitions the loss is
//!
//! `L = L_clip + ent_coef L_ent + vf_coef L_vf`, with
//! - `L_clip = -mean(min(r A, clip(r, 1 - clip_range, 1 + clip_range) A))`, `r = exp(log pi(a|s) -
//!   log pi_old(a|s))`, `A` the GAE advantages, normalised over the minibatch (mean 0, standard
//!   deviation 1 with Bessel's correction, `+1e-8`) when `normalize_advantage` is set and `M > 1`;
//! - `L_vf = mean((V(s) - R)^2)` with `R` the GAE returns (no value clipping, SB3's default);
//! - `L_ent = -mean(H)`, `H` the entropy of the policy's Gaussian.
//!
//! The gradient of `L` with respect to every parameter (mean network, `log_std`, value network) is
//! computed by hand ([`loss_and_grad`], checked against finite differences in the tests), rescaled
//! to an L2 norm of at most `max_grad_norm`, and applied by one Adam step.
//!
//! Reported statistics follow SB3's logger: policy, value and entropy losses and the clip fraction
//! (`|r - 1| > clip_range`) are means over every minibatch of every epoch; `approx_kl`
//! (`mean((r - 1) - log r)`) is the mean over the last epoch's minibatches.

pub(crate) mod loss;

pub(crate) use loss::PpoScratch;
use loss::loss_and_grad_sharded;

use crate::adam::{Adam, clip_grad_norm};
use crate::buffer::RolloutBuffer;
use crate::config::PpoConfig;
use crate::error::{NetworkError, TrainError};
use crate::gaussian::GaussianMlp;
use crate::rng::shuffle;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How many shards (threads) the update splits each minibatch into for `num_envs` environments:
/// `min(num_envs, batch_size / 32)`, at least 1. A pure function of the configuration, so that the
/// order of every sum, and hence the result, is the same on every run with the same `num_envs`.
pub(crate) fn update_shards(num_envs: usize, batch_size: usize) -> usize {
    num_envs.min(batch_size / 32).max(1)
}

/// Statistics of one update.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Mean `L_clip` over all minibatches.
    pub policy_loss: f64,
    /// Mean `L_vf` over all minibatches.
    pub value_loss: f64,
    /// Mean `L_ent` (minus the entropy, nats) over all minibatches.
    pub entropy_loss: f64,
    /// Mean approximate KL divergence over the last epoch's minibatches.
    pub approx_kl: f64,
    /// Mean clip fraction over all minibatches.
    pub clip_fraction: f64,
    /// Mean total loss over all minibatches.
    pub loss: f64,
    /// Mean gradient L2 norm before clipping.
    pub grad_norm: f64,
    /// Explained variance of the buffer's returns by its value estimates.
    pub explained_variance: f64,
    /// Gradient steps taken.
    pub gradient_steps: u64,
}

/// Which update this is and how many threads it uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct UpdateRun {
    /// Update number (0-based), for error messages.
    pub(crate) update_index: u64,
    /// Threads per minibatch (see [`update_shards`]).
    pub(crate) shards: usize,
}

/// One PPO update of `policy` on `buffer` (advantages and returns already computed), each
/// minibatch's gradient computed in `run.shards` threads (see [`update_shards`]).
///
/// # Errors
/// [`TrainError::NonFinite`] if a loss or gradient becomes NaN or infinite (training diverged);
/// [`TrainError::Network`] if the buffer does not fit the policy.
pub(crate) fn update(
    policy: &mut GaussianMlp,
    adam: &mut Adam,
    buffer: &RolloutBuffer,
    config: &PpoConfig,
    rng: &mut ChaCha8Rng,
    scratch: &mut PpoScratch,
    run: UpdateRun,
) -> Result<UpdateStats, TrainError> {
    let UpdateRun {
        update_index,
        shards,
    } = run;
    let n = buffer.len();
    if n == 0
        || buffer.obs_dim() != policy.observation_dim()
        || buffer.act_dim() != policy.action_dim()
    {
        return Err(NetworkError::InputShape {
            expected: policy.observation_dim(),
            got: buffer.obs_dim(),
        }
        .into());
    }
    let mut indices = std::mem::take(&mut scratch.indices);
    indices.clear();
    indices.extend(0..n);
    let mut grad = std::mem::take(&mut scratch.grad);
    grad.resize(policy.num_params(), 0.0);
    let mut mb = std::mem::take(&mut scratch.minibatch);
    let mut stats = UpdateStats::default();
    let mut batches = 0u64;
    let (mut kl_sum, mut kl_count) = (0.0, 0u64);
    let result = (|| {
        for epoch in 0..config.n_epochs {
            shuffle(rng, &mut indices);
            if epoch + 1 == config.n_epochs {
                kl_sum = 0.0;
                kl_count = 0;
            }
            for chunk in indices.chunks(config.batch_size) {
                mb.gather(buffer, chunk);
                let parts = loss_and_grad_sharded(policy, &mb, config, scratch, &mut grad, shards)?;
                if !parts.total.is_finite() {
                    return Err(TrainError::NonFinite {
                        update: update_index,
                        quantity: "loss",
                        value: parts.total,
                    });
                }
                let norm = clip_grad_norm(&mut grad, config.max_grad_norm);
                if !norm.is_finite() {
                    return Err(TrainError::NonFinite {
                        update: update_index,
                        quantity: "gradient norm",
                        value: norm,
                    });
                }
                adam.step(&mut policy.params, &grad, config.learning_rate);
                stats.policy_loss += parts.policy_loss;
                stats.value_loss += parts.value_loss;
                stats.entropy_loss += parts.entropy_loss;
                stats.clip_fraction += parts.clip_fraction;
                stats.loss += parts.total;
                stats.grad_norm += norm;
                kl_sum += parts.approx_kl;
                kl_count += 1;
                batches += 1;
            }
        }
        Ok(())
    })();
    scratch.indices = indices;
    scratch.grad = grad;
    scratch.minibatch = mb;
    result?;
    let b = batches.max(1) as f64;
    stats.policy_loss /= b;
    stats.value_loss /= b;
    stats.entropy_loss /= b;
    stats.clip_fraction /= b;
    stats.loss /= b;
    stats.grad_norm /= b;
    stats.approx_kl = kl_sum / kl_count.max(1) as f64;
    stats.explained_variance = buffer.explained_variance();
    stats.gradient_steps = batches;
    if let Some(i) = policy.params.iter().position(|p| !p.is_finite()) {
        return Err(TrainError::NonFinite {
            update: update_index,
            quantity: "parameter",
            value: policy.params[i],
        });
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::loss::tests::{minibatch, policy_with, small_config};
    use super::*;
    use crate::rng::stream;
    use rat_core::spec::ActionSpace;

    #[test]
    fn update_lowers_the_loss_and_is_deterministic() {
        let c = {
            let mut c = small_config();
            c.batch_size = 16;
            c.n_epochs = 4;
            c.learning_rate = 1e-3;
            c
        };
        let run = |shards: usize| {
            let mut p = policy_with(ActionSpace::Hierarchical, &c);
            let mut b = RolloutBuffer::new(2, 32, 12, 4);
            let mb = minibatch(&p, 64);
            for (e, s) in b.segments_mut().iter_mut().enumerate() {
                let r = e * 32..(e + 1) * 32;
                s.obs
                    .copy_from_slice(&mb.obs.as_slice()[r.start * 12..r.end * 12]);
                s.actions
                    .copy_from_slice(&mb.actions.as_slice()[r.start * 4..r.end * 4]);
                s.log_probs.copy_from_slice(&mb.old_log_probs[r.clone()]);
                s.advantages.copy_from_slice(&mb.advantages[r.clone()]);
                s.returns.copy_from_slice(&mb.returns[r]);
            }
            let mut adam = Adam::new(p.num_params(), c.adam);
            let mut rng = stream(4, crate::rng::STREAM_SHUFFLE);
            let mut s = PpoScratch::new();
            let first = update(
                &mut p,
                &mut adam,
                &b,
                &c,
                &mut rng,
                &mut s,
                UpdateRun {
                    update_index: 0,
                    shards,
                },
            )
            .unwrap();
            let mut last = first;
            for k in 1..5 {
                last = update(
                    &mut p,
                    &mut adam,
                    &b,
                    &c,
                    &mut rng,
                    &mut s,
                    UpdateRun {
                        update_index: k,
                        shards,
                    },
                )
                .unwrap();
            }
            (first, last, p.params().to_vec())
        };
        let (first, last, params) = run(1);
        assert!(
            last.value_loss < first.value_loss,
            "{} -> {}",
            first.value_loss,
            last.value_loss
        );
        assert_eq!(first.gradient_steps, 4 * 4);
        let (_, _, again) = run(1);
        assert_eq!(
            params, again,
            "same seed, same data: bit-identical parameters"
        );
        // Two shards: the same update up to rounding, and bit-identical run to run.
        let (_, _, two) = run(2);
        assert_eq!(two, run(2).2);
        let drift = params
            .iter()
            .zip(&two)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(drift < 1e-9, "{drift}");
    }
}
