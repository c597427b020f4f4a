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

use crate::adam::{Adam, clip_grad_norm};
use crate::buffer::RolloutBuffer;
use crate::config::PpoConfig;
use crate::dist::{gaussian_entropy, log_prob};
use crate::error::{NetworkError, TrainError};
use crate::gaussian::GaussianMlp;
use crate::mlp::MlpWorkspace;
use crate::rng::shuffle;
use nalgebra::DMatrix;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The transitions of one minibatch, gathered from the buffer (one sample per column).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Minibatch {
    /// Normalised observations (`obs_dim x M`).
    pub obs: DMatrix<f64>,
    /// Env actions (`act_dim x M`).
    pub actions: DMatrix<f64>,
    /// Log-probabilities under the policy that collected them.
    pub old_log_probs: Vec<f64>,
    /// GAE advantages (not yet normalised).
    pub advantages: Vec<f64>,
    /// Value targets.
    pub returns: Vec<f64>,
}

impl Minibatch {
    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.old_log_probs.len()
    }

    /// True for an empty minibatch.
    pub fn is_empty(&self) -> bool {
        self.old_log_probs.is_empty()
    }

    /// Fills `self` with the transitions `indices` of `buffer`, reusing the allocations.
    pub fn gather(&mut self, buffer: &RolloutBuffer, indices: &[usize]) {
        let (od, ad, m) = (buffer.obs_dim(), buffer.act_dim(), indices.len());
        if self.obs.shape() != (od, m) {
            self.obs = DMatrix::zeros(od, m);
            self.actions = DMatrix::zeros(ad, m);
        }
        self.old_log_probs.clear();
        self.advantages.clear();
        self.returns.clear();
        let obs = self.obs.as_mut_slice();
        let act = self.actions.as_mut_slice();
        for (k, &i) in indices.iter().enumerate() {
            let (s, t) = buffer.transition(i);
            obs[k * od..(k + 1) * od].copy_from_slice(&s.obs[t * od..(t + 1) * od]);
            act[k * ad..(k + 1) * ad].copy_from_slice(&s.actions[t * ad..(t + 1) * ad]);
            self.old_log_probs.push(s.log_probs[t]);
            self.advantages.push(s.advantages[t]);
            self.returns.push(s.returns[t]);
        }
    }
}

/// The terms of the loss on one minibatch.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LossParts {
    /// `L_clip + ent_coef L_ent + vf_coef L_vf`.
    pub total: f64,
    /// `L_clip`.
    pub policy_loss: f64,
    /// `L_vf`.
    pub value_loss: f64,
    /// `L_ent = -H` (nats).
    pub entropy_loss: f64,
    /// `mean((r - 1) - log r)`.
    pub approx_kl: f64,
    /// Fraction of transitions with `|r - 1| > clip_range`.
    pub clip_fraction: f64,
}

/// Scratch space of one shard of a minibatch.
#[derive(Debug, Clone, Default)]
struct ShardScratch {
    actor: MlpWorkspace,
    critic: MlpWorkspace,
    d_mean: DMatrix<f64>,
    d_value: DMatrix<f64>,
    d_log_std: Vec<f64>,
    dm: Vec<f64>,
    ds: Vec<f64>,
    grad: Vec<f64>,
}

/// Reusable buffers of the update.
#[derive(Debug, Clone, Default)]
pub struct PpoScratch {
    shards: Vec<ShardScratch>,
    adv: Vec<f64>,
    grad: Vec<f64>,
    minibatch: Minibatch,
    indices: Vec<usize>,
}

impl PpoScratch {
    /// Empty scratch space (allocates on first use).
    pub fn new() -> Self {
        Self::default()
    }
}

/// How many shards (threads) the update splits each minibatch into for `num_envs` environments:
/// `min(num_envs, batch_size / 32)`, at least 1. A pure function of the configuration, so that the
/// order of every sum, and hence the result, is the same on every run with the same `num_envs`.
pub fn update_shards(num_envs: usize, batch_size: usize) -> usize {
    num_envs.min(batch_size / 32).max(1)
}

/// The loss terms of the transitions `range` of `mb` (sums divided by the minibatch size `m`, no
/// entropy term), their gradient written into `s.grad`.
#[allow(clippy::too_many_arguments)]
fn shard_loss_and_grad(
    policy: &GaussianMlp,
    mb: &Minibatch,
    adv: &[f64],
    start: usize,
    len: usize,
    config: &PpoConfig,
    s: &mut ShardScratch,
) -> Result<(LossParts, usize), NetworkError> {
    let ad = policy.action_dim();
    let m = mb.len() as f64;
    s.grad.clear();
    s.grad.resize(policy.num_params(), 0.0);
    let params = &policy.params;
    let obs = mb.obs.columns(start, len);
    let mean = policy.actor.forward(params, &obs, &mut s.actor)?;
    let values = policy.critic.forward(params, &obs, &mut s.critic)?;
    let log_std = policy.log_std();
    let (low, high) = policy.action_bounds();
    if s.d_mean.shape() != (ad, len) {
        s.d_mean = DMatrix::zeros(ad, len);
        s.d_value = DMatrix::zeros(1, len);
    }
    s.d_log_std.clear();
    s.d_log_std.resize(ad, 0.0);
    s.dm.resize(ad, 0.0);
    s.ds.resize(ad, 0.0);
    let eps = config.clip_range;
    let mut parts = LossParts::default();
    let mut clipped = 0usize;
    let means = mean.as_slice();
    let acts = &mb.actions.as_slice()[start * ad..(start + len) * ad];
    for k in 0..len {
        let i = start + k;
        let lp = log_prob(
            &acts[k * ad..(k + 1) * ad],
            &means[k * ad..(k + 1) * ad],
            log_std,
            low,
            high,
            Some(&mut s.dm),
            Some(&mut s.ds),
        );
        let log_ratio = lp - mb.old_log_probs[i];
        let ratio = log_ratio.exp();
        let a = adv[i];
        let s1 = ratio * a;
        let s2 = ratio.clamp(1.0 - eps, 1.0 + eps) * a;
        parts.policy_loss -= s1.min(s2) / m;
        // d L_clip / d log pi_i: the unclipped term carries the gradient when it is the minimum.
        let g = if s1 <= s2 { -a * ratio / m } else { 0.0 };
        for j in 0..ad {
            s.d_mean[(j, k)] = g * s.dm[j];
            s.d_log_std[j] += g * s.ds[j];
        }
        clipped += usize::from((ratio - 1.0).abs() > eps);
        parts.approx_kl += ((ratio - 1.0) - log_ratio) / m;
        let err = values[(0, k)] - mb.returns[i];
        parts.value_loss += err * err / m;
        s.d_value[(0, k)] = config.vf_coef * 2.0 * err / m;
    }
    policy
        .actor
        .backward(params, &mut s.actor, &s.d_mean, &mut s.grad, None)?;
    policy
        .critic
        .backward(params, &mut s.critic, &s.d_value, &mut s.grad, None)?;
    for (g, d) in s.grad[policy.log_std_at..policy.log_std_at + ad]
        .iter_mut()
        .zip(&s.d_log_std)
    {
        *g += d;
    }
    Ok((parts, clipped))
}

/// The loss on `mb` and its gradient with respect to all of `policy`'s parameters, written into
/// `grad` (overwritten; length [`GaussianMlp::num_params`]), computed in one thread.
///
/// # Errors
/// [`NetworkError`] if the minibatch does not fit the policy's dimensions.
pub fn loss_and_grad(
    policy: &GaussianMlp,
    mb: &Minibatch,
    config: &PpoConfig,
    scratch: &mut PpoScratch,
    grad: &mut [f64],
) -> Result<LossParts, NetworkError> {
    loss_and_grad_sharded(policy, mb, config, scratch, grad, 1)
}

/// As [`loss_and_grad`], with the minibatch split into `shards` contiguous parts computed on
/// `shards` threads (the calling thread and `shards - 1` scoped helpers). The parts' gradients are
/// added in shard order, so the result depends on `shards` (in the last bits) but never on thread
/// timing.
///
/// # Errors
/// [`NetworkError`] if the minibatch does not fit the policy's dimensions, or a helper thread
/// failed.
pub fn loss_and_grad_sharded(
    policy: &GaussianMlp,
    mb: &Minibatch,
    config: &PpoConfig,
    scratch: &mut PpoScratch,
    grad: &mut [f64],
    shards: usize,
) -> Result<LossParts, NetworkError> {
    let m = mb.len();
    let ad = policy.action_dim();
    if grad.len() != policy.num_params() {
        return Err(NetworkError::ParamLength {
            expected: policy.num_params(),
            got: grad.len(),
        });
    }
    if mb.actions.nrows() != ad
        || mb.actions.ncols() != m
        || mb.obs.ncols() != m
        || mb.obs.nrows() != policy.observation_dim()
        || m == 0
    {
        return Err(NetworkError::InputShape {
            expected: ad,
            got: mb.actions.nrows(),
        });
    }
    let shards = shards.clamp(1, m);
    scratch.adv.clear();
    scratch.adv.extend_from_slice(&mb.advantages);
    if config.normalize_advantage && m > 1 {
        let mu = scratch.adv.iter().sum::<f64>() / m as f64;
        let sd =
            (scratch.adv.iter().map(|a| (a - mu) * (a - mu)).sum::<f64>() / (m - 1) as f64).sqrt();
        for a in &mut scratch.adv {
            *a = (*a - mu) / (sd + 1e-8);
        }
    }
    if scratch.shards.len() < shards {
        scratch.shards.resize_with(shards, ShardScratch::default);
    }
    let bounds: Vec<(usize, usize)> = (0..shards)
        .map(|k| (k * m / shards, (k + 1) * m / shards - k * m / shards))
        .collect();
    let adv = &scratch.adv;
    let (first, rest) = scratch.shards.split_at_mut(1);
    let results: Vec<Result<(LossParts, usize), NetworkError>> = if shards == 1 {
        vec![shard_loss_and_grad(
            policy,
            mb,
            adv,
            0,
            m,
            config,
            &mut first[0],
        )]
    } else {
        std::thread::scope(|scope| {
            let helpers: Vec<_> = rest[..shards - 1]
                .iter_mut()
                .zip(&bounds[1..])
                .map(|(s, &(start, len))| {
                    scope.spawn(move || shard_loss_and_grad(policy, mb, adv, start, len, config, s))
                })
                .collect();
            let mut out = vec![shard_loss_and_grad(
                policy,
                mb,
                adv,
                bounds[0].0,
                bounds[0].1,
                config,
                &mut first[0],
            )];
            out.extend(
                helpers
                    .into_iter()
                    .map(|h| h.join().unwrap_or(Err(NetworkError::ShardFailed))),
            );
            out
        })
    };
    let mut parts = LossParts::default();
    let mut clipped = 0usize;
    grad.fill(0.0);
    for (r, s) in results.into_iter().zip(scratch.shards.iter()) {
        let (p, c) = r?;
        parts.policy_loss += p.policy_loss;
        parts.value_loss += p.value_loss;
        parts.approx_kl += p.approx_kl;
        clipped += c;
        for (g, x) in grad.iter_mut().zip(&s.grad) {
            *g += x;
        }
    }
    let log_std = policy.log_std();
    parts.clip_fraction = clipped as f64 / m as f64;
    parts.entropy_loss = -gaussian_entropy(log_std);
    parts.total = parts.policy_loss
        + config.ent_coef * parts.entropy_loss
        + config.vf_coef * parts.value_loss;
    // d(ent_coef * -H)/d log_std_j = -ent_coef.
    for g in &mut grad[policy.log_std_at..policy.log_std_at + ad] {
        *g -= config.ent_coef;
    }
    Ok(parts)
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
pub struct UpdateRun {
    /// Update number (0-based), for error messages.
    pub update_index: u64,
    /// Threads per minibatch (see [`update_shards`]).
    pub shards: usize,
}

/// One PPO update of `policy` on `buffer` (advantages and returns already computed), each
/// minibatch's gradient computed in `run.shards` threads (see [`update_shards`]).
///
/// # Errors
/// [`TrainError::NonFinite`] if a loss or gradient becomes NaN or infinite (training diverged);
/// [`TrainError::Network`] if the buffer does not fit the policy.
pub fn update(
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
    use super::*;
    use crate::rng::stream;
    use rat_core::spec::ActionSpace;

    fn small_config() -> PpoConfig {
        let mut c = PpoConfig::sb3();
        c.network.policy_hidden = vec![6, 5];
        c.network.value_hidden = vec![7];
        c.ent_coef = 0.03;
        c.clip_range = 0.2;
        c
    }

    /// A minibatch with interior and clipped actions, ratios inside and outside the clip range, and
    /// advantages of both signs.
    fn minibatch(policy: &GaussianMlp, m: usize) -> Minibatch {
        let (od, ad) = (policy.observation_dim(), policy.action_dim());
        let mut mb = Minibatch {
            obs: DMatrix::from_fn(od, m, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin()),
            actions: DMatrix::from_fn(ad, m, |i, j| match (i + 2 * j) % 5 {
                0 => 0.0,
                1 => 1.0,
                k => 0.2 * k as f64,
            }),
            ..Minibatch::default()
        };
        let mut ws = MlpWorkspace::new();
        let mean = policy
            .actor
            .forward(&policy.params, &mb.obs.as_view(), &mut ws)
            .unwrap()
            .clone();
        for i in 0..m {
            let lp = log_prob(
                &mb.actions.as_slice()[i * ad..(i + 1) * ad],
                &mean.as_slice()[i * ad..(i + 1) * ad],
                policy.log_std(),
                0.0,
                1.0,
                None,
                None,
            );
            // Old log-probs offset so ratios spread over [0.6, 1.5].
            let offset = [0.0, 0.45, -0.35, 0.1, -0.5, 0.3][i % 6];
            mb.old_log_probs.push(lp + offset);
            mb.advantages.push(((i as f64) * 1.3).sin() * 2.0);
            mb.returns.push(((i as f64) * 0.7).cos());
        }
        mb
    }

    fn policy_with(space: ActionSpace, c: &PpoConfig) -> GaussianMlp {
        let mut p = GaussianMlp::new(space, &c.network, c.obs_norm, 3).unwrap();
        // Larger mean-network output weights than the init, and distinct log-stds, so that every
        // term has a sizeable gradient.
        let ls = p.log_std_at;
        for (k, v) in p.params[..ls].iter_mut().enumerate() {
            *v += 0.05 * ((k as f64) * 0.77).sin();
        }
        for (j, l) in p.params[ls..ls + space.action_dim()].iter_mut().enumerate() {
            *l = -0.3 + 0.1 * j as f64;
        }
        p
    }

    #[test]
    fn ppo_loss_gradient_matches_finite_differences() {
        let c = small_config();
        let mut p = policy_with(ActionSpace::Hierarchical, &c);
        let mb = minibatch(&p, 12);
        let mut s = PpoScratch::new();
        let mut grad = vec![0.0; p.num_params()];
        let parts = loss_and_grad(&p, &mb, &c, &mut s, &mut grad).unwrap();
        assert!(
            parts.clip_fraction > 0.1 && parts.clip_fraction < 0.9,
            "{}",
            parts.clip_fraction
        );
        let h = 1e-6;
        let mut g2 = vec![0.0; p.num_params()];
        let mut worst = 0.0f64;
        for (i, &gi) in grad.iter().enumerate() {
            let orig = p.params[i];
            p.params[i] = orig + h;
            let lp = loss_and_grad(&p, &mb, &c, &mut s, &mut g2).unwrap().total;
            p.params[i] = orig - h;
            let lm = loss_and_grad(&p, &mb, &c, &mut s, &mut g2).unwrap().total;
            p.params[i] = orig;
            let fd = (lp - lm) / (2.0 * h);
            let err = (fd - gi).abs() / (1e-4 + fd.abs().max(gi.abs()));
            worst = worst.max(err);
            assert!(
                (fd - gi).abs() < 1e-6 + 1e-4 * fd.abs(),
                "param {i}: fd {fd}, analytic {}",
                gi
            );
        }
        assert!(worst < 1e-3, "worst relative error {worst}");
        // The mean, log-std and value parts all have non-zero gradients.
        let ls = p.log_std_at;
        assert!(grad[..ls].iter().any(|g| g.abs() > 1e-4));
        assert!(grad[ls..ls + 4].iter().all(|g| g.abs() > 1e-4));
        assert!(grad[ls + 4..].iter().any(|g| g.abs() > 1e-4));
    }

    #[test]
    fn ratio_one_gives_the_plain_policy_gradient() {
        // At the collecting policy (ratio 1, nothing clipped) L_clip = -mean(A).
        let mut c = small_config();
        c.normalize_advantage = false;
        let p = policy_with(ActionSpace::Joint, &c);
        let mut mb = minibatch(&p, 8);
        let mut s = PpoScratch::new();
        let mut ws = MlpWorkspace::new();
        let mean = p
            .actor
            .forward(&p.params, &mb.obs.as_view(), &mut ws)
            .unwrap()
            .clone();
        for i in 0..8 {
            mb.old_log_probs[i] = log_prob(
                &mb.actions.as_slice()[i * 8..(i + 1) * 8],
                &mean.as_slice()[i * 8..(i + 1) * 8],
                p.log_std(),
                -1.0,
                1.0,
                None,
                None,
            );
        }
        let mut grad = vec![0.0; p.num_params()];
        let parts = loss_and_grad(&p, &mb, &c, &mut s, &mut grad).unwrap();
        let mean_adv = mb.advantages.iter().sum::<f64>() / 8.0;
        assert!((parts.policy_loss + mean_adv).abs() < 1e-12);
        assert_eq!(parts.clip_fraction, 0.0);
        assert!(parts.approx_kl.abs() < 1e-15);
    }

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

    #[test]
    fn sharded_gradients_equal_the_single_threaded_gradient() {
        let c = small_config();
        let p = policy_with(ActionSpace::Hierarchical, &c);
        let mb = minibatch(&p, 37);
        let mut s = PpoScratch::new();
        let mut g1 = vec![0.0; p.num_params()];
        let one = loss_and_grad(&p, &mb, &c, &mut s, &mut g1).unwrap();
        for shards in [2, 3, 37, 100] {
            let mut gk = vec![0.0; p.num_params()];
            let k = loss_and_grad_sharded(&p, &mb, &c, &mut s, &mut gk, shards).unwrap();
            assert!((one.total - k.total).abs() < 1e-13, "{shards}");
            assert_eq!(one.clip_fraction, k.clip_fraction);
            for (a, b) in g1.iter().zip(&gk) {
                assert!(
                    (a - b).abs() < 1e-13 * (1.0 + a.abs()),
                    "{shards}: {a} vs {b}"
                );
            }
        }
        assert_eq!(update_shards(2, 64), 2);
        assert_eq!(update_shards(8, 64), 2);
        assert_eq!(update_shards(1, 64), 1);
        assert_eq!(update_shards(4, 16), 1);
    }

    #[test]
    fn mismatched_minibatches_are_typed_errors() {
        let c = small_config();
        let p = policy_with(ActionSpace::Hierarchical, &c);
        let mut s = PpoScratch::new();
        let mut grad = vec![0.0; 3];
        let mb = minibatch(&p, 4);
        assert!(matches!(
            loss_and_grad(&p, &mb, &c, &mut s, &mut grad),
            Err(NetworkError::ParamLength { .. })
        ));
        let mut grad = vec![0.0; p.num_params()];
        assert!(loss_and_grad(&p, &Minibatch::default(), &c, &mut s, &mut grad).is_err());
    }
}
