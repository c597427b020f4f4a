//! The PPO loss on one minibatch and its gradient, single-threaded or split over threads.

use crate::buffer::RolloutBuffer;
use crate::config::PpoConfig;
use crate::dist::{gaussian_entropy, log_prob};
use crate::error::NetworkError;
use crate::gaussian::GaussianMlp;
use crate::mlp::MlpWorkspace;
use nalgebra::DMatrix;

/// The transitions of one minibatch, gathered from the buffer (one sample per column).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Minibatch {
    /// Normalised observations (`obs_dim x M`).
    pub(crate) obs: DMatrix<f64>,
    /// Env actions (`act_dim x M`).
    pub(crate) actions: DMatrix<f64>,
    /// Log-probabilities under the policy that collected them.
    pub(crate) old_log_probs: Vec<f64>,
    /// GAE advantages (not yet normalised).
    pub(crate) advantages: Vec<f64>,
    /// Value targets.
    pub(crate) returns: Vec<f64>,
}

impl Minibatch {
    /// Number of transitions.
    pub(crate) fn len(&self) -> usize {
        self.old_log_probs.len()
    }

    /// Fills `self` with the transitions `indices` of `buffer`, reusing the allocations.
    pub(crate) fn gather(&mut self, buffer: &RolloutBuffer, indices: &[usize]) {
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
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct LossParts {
    /// `L_clip + ent_coef L_ent + vf_coef L_vf`.
    pub(crate) total: f64,
    /// `L_clip`.
    pub(crate) policy_loss: f64,
    /// `L_vf`.
    pub(crate) value_loss: f64,
    /// `L_ent = -H` (nats).
    pub(crate) entropy_loss: f64,
    /// `mean((r - 1) - log r)`.
    pub(crate) approx_kl: f64,
    /// Fraction of transitions with `|r - 1| > clip_range`.
    pub(crate) clip_fraction: f64,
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
pub(crate) struct PpoScratch {
    shards: Vec<ShardScratch>,
    adv: Vec<f64>,
    /// The update's gradient (see [`update`](super::update)).
    pub(super) grad: Vec<f64>,
    /// The update's minibatch.
    pub(super) minibatch: Minibatch,
    /// The update's shuffled transition indices.
    pub(super) indices: Vec<usize>,
}

impl PpoScratch {
    /// Empty scratch space (allocates on first use).
    pub(crate) fn new() -> Self {
        Self::default()
    }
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
#[cfg(test)]
pub(crate) fn loss_and_grad(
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
pub(crate) fn loss_and_grad_sharded(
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::ppo::update_shards;
    use rat_core::spec::ActionSpace;

    pub(crate) fn small_config() -> PpoConfig {
        let mut c = PpoConfig::sb3();
        c.network.policy_hidden = vec![6, 5];
        c.network.value_hidden = vec![7];
        c.ent_coef = 0.03;
        c.clip_range = 0.2;
        c
    }

    /// A minibatch with interior and clipped actions, ratios inside and outside the clip range, and
    /// advantages of both signs.
    pub(crate) fn minibatch(policy: &GaussianMlp, m: usize) -> Minibatch {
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
        let mut ws = MlpWorkspace::default();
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

    pub(crate) fn policy_with(space: ActionSpace, c: &PpoConfig) -> GaussianMlp {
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
        let mut ws = MlpWorkspace::default();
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
