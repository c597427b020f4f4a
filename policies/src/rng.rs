//! Random streams: one ChaCha8 stream per purpose, all derived from the run seed, with a state that
//! checkpoints capture exactly.
//!
//! Every random draw of training comes from one of these streams, consumed in an order that depends
//! only on the data (never on thread timing): stream 0 of the run seed initialises the networks,
//! stream 1 shuffles minibatches on the trainer thread, and stream `16 + k` samples the actions of
//! environment `k` on its worker thread (stream 2 is the sampler a
//! [`GaussianMlp`](crate::GaussianMlp) acting stochastically through the `Policy` trait uses,
//! outside training). Episode reset seeds are a pure function of (run seed, environment, episode
//! number), see [`episode_seed`]. Generators are saved exactly as [`RngState`]s.
//!
//! The samplers are written here (Box-Muller, multiply-shift) rather than taken from a
//! distributions crate so that their output is pinned by this crate's tests, whatever the versions
//! of other crates.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Stream of the network initialisation.
pub(crate) const STREAM_INIT: u64 = 0;
/// Stream of the minibatch shuffling.
pub(crate) const STREAM_SHUFFLE: u64 = 1;
/// Stream of the sampler a [`GaussianMlp`](crate::GaussianMlp) uses when it acts stochastically
/// through the `Policy` trait (outside training).
pub(crate) const STREAM_ACT: u64 = 2;
/// Stream of environment 0's action noise; environment `k` uses `STREAM_ENV0 + k`.
pub(crate) const STREAM_ENV0: u64 = 16;

/// The generator of `stream` for the run `seed`.
pub(crate) fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// A uniform draw in `(0, 1]` with 53 random bits.
#[inline]
pub(crate) fn uniform_open0(rng: &mut ChaCha8Rng) -> f64 {
    ((rng.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal draw (Box-Muller; consumes two `u64`).
#[inline]
pub(crate) fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = uniform_open0(rng);
    let u2 = uniform_open0(rng);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A uniform index in `0..n` (multiply-shift; `n` must be positive).
#[inline]
pub(crate) fn uniform_index(rng: &mut ChaCha8Rng, n: usize) -> usize {
    ((u128::from(rng.next_u64()) * n as u128) >> 64) as usize
}

/// Fisher-Yates shuffle of `items`.
pub(crate) fn shuffle<T>(rng: &mut ChaCha8Rng, items: &mut [T]) {
    for i in (1..items.len()).rev() {
        let j = uniform_index(rng, i + 1);
        items.swap(i, j);
    }
}

/// SplitMix64 finaliser: a bijective mix of 64 bits.
#[inline]
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The reset seed of episode `episode` (0-based) of environment `env` in the training run `seed`:
/// resetting an env with it reproduces that training episode's start (its start noise and, with
/// domain randomisation, after salting, its sampled robot).
pub fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    mix64(mix64(mix64(seed) ^ env as u64) ^ episode)
}

/// The exact state of a ChaCha8 generator (key, stream, position), serialisable: how a
/// [`Checkpoint`](crate::checkpoint::Checkpoint) saves the shuffling generator and each
/// environment's action-noise generator.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RngState {
    /// The 256-bit key, hex.
    pub key: String,
    /// The stream number.
    pub stream: u64,
    /// Position in 32-bit words from the start of the stream (a `u128`), decimal.
    pub word_pos: String,
}

impl RngState {
    /// Captures `rng`.
    pub(crate) fn capture(rng: &ChaCha8Rng) -> RngState {
        RngState {
            key: rng.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    /// The generator in this state, or `None` if a field is malformed.
    pub(crate) fn restore(&self) -> Option<ChaCha8Rng> {
        if self.key.len() != 64 || !self.key.is_ascii() {
            return None;
        }
        let mut key = [0u8; 32];
        for (i, k) in key.iter_mut().enumerate() {
            *k = u8::from_str_radix(&self.key[2 * i..2 * i + 2], 16).ok()?;
        }
        let pos: u128 = self.word_pos.parse().ok()?;
        let mut rng = ChaCha8Rng::from_seed(key);
        rng.set_stream(self.stream);
        rng.set_word_pos(pos);
        Some(rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_round_trip_continues_the_stream() {
        let mut a = stream(42, 7);
        for _ in 0..13 {
            a.next_u32();
        }
        let s = RngState::capture(&a);
        let mut b = s.restore().unwrap();
        for _ in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        assert!(
            RngState {
                key: "zz".into(),
                ..s.clone()
            }
            .restore()
            .is_none()
        );
        assert!(
            RngState {
                word_pos: "-1".into(),
                ..s
            }
            .restore()
            .is_none()
        );
    }

    #[test]
    fn streams_differ_and_normals_have_unit_variance() {
        let mut a = stream(1, STREAM_ENV0);
        let mut b = stream(1, STREAM_ENV0 + 1);
        assert_ne!(a.next_u64(), b.next_u64());
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut a)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.01, "{var}");
    }

    #[test]
    fn shuffle_is_a_permutation_and_uniform_index_in_range() {
        let mut rng = stream(3, STREAM_SHUFFLE);
        let mut v: Vec<usize> = (0..1000).collect();
        shuffle(&mut rng, &mut v);
        assert_ne!(v, (0..1000).collect::<Vec<_>>());
        let mut s = v.clone();
        s.sort();
        assert_eq!(s, (0..1000).collect::<Vec<_>>());
        assert!((0..10_000).all(|_| uniform_index(&mut rng, 7) < 7));
    }

    #[test]
    fn episode_seeds_are_distinct() {
        let seeds: std::collections::HashSet<u64> = (0..4)
            .flat_map(|e| (0..100).map(move |k| episode_seed(9, e, k)))
            .collect();
        assert_eq!(seeds.len(), 400);
    }
}
