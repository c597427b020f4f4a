//! The observation's IMU part as a pipeline of stages, in the manner of Gymnasium's observation
//! wrappers: every physics step's IMU sample passes through [`ImuLatency`], then [`ImuNoise`], then
//! the [`ClusterMean`] filter of the timing pool (eq. 10-11), whose value at the end of the RL step
//! is the observation's velocity and gyro. The reward sees the undelayed, noise-free samples through
//! a filter of its own.
//!
//! Each stage is a small [`ImuStage`]; a stage whose setting is zero passes samples through and
//! draws no random numbers.

use crate::cluster::ClusterFilter;
use crate::spec::{ImuNoiseSpec, MAX_IMU_LATENCY_STEPS};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One physics step's IMU reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ImuSample {
    /// Linear velocity (m/s), in the reward's velocity frame.
    pub(crate) velocity: Vector3<f64>,
    /// Angular velocity (rad/s), body frame.
    pub(crate) gyro: Vector3<f64>,
}

/// One stage of the IMU pipeline. Implementations must not allocate in any method.
pub(crate) trait ImuStage: Send {
    /// Start of an episode; `seed` is the reset seed.
    fn reset(&mut self, seed: u64);

    /// Start of an RL step.
    fn begin_step(&mut self) {}

    /// Transforms one physics step's sample.
    fn apply(&mut self, sample: ImuSample) -> ImuSample;
}

/// A fixed IMU latency: every sample comes out `steps` physics steps late (the oldest sample
/// while the delay line fills up after a reset).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ImuLatency {
    steps: u32,
    line: DelayLine,
}

impl ImuLatency {
    /// A latency of `steps` physics steps (at most [`MAX_IMU_LATENCY_STEPS`]; more is clamped).
    pub(crate) fn new(steps: u32) -> Self {
        ImuLatency {
            steps: steps.min(MAX_IMU_LATENCY_STEPS),
            line: DelayLine::default(),
        }
    }

    /// Changes the latency; the samples already stored stay.
    pub(crate) fn set_steps(&mut self, steps: u32) {
        self.steps = steps.min(MAX_IMU_LATENCY_STEPS);
    }
}

impl ImuStage for ImuLatency {
    fn reset(&mut self, _: u64) {
        self.line.clear();
    }

    #[inline]
    fn apply(&mut self, s: ImuSample) -> ImuSample {
        if self.steps > 0 {
            let (velocity, gyro) = self.line.push(s.velocity, s.gyro, self.steps);
            ImuSample { velocity, gyro }
        } else {
            s
        }
    }
}

/// White Gaussian noise on the velocity and the gyro, drawn from the reset seed (velocity first,
/// three numbers per non-zero deviation and sample).
#[derive(Debug, Clone)]
pub(crate) struct ImuNoise {
    velocity_std_mps: f64,
    gyro_std_radps: f64,
    rng: ChaCha8Rng,
}

impl ImuNoise {
    /// Noise of the given standard deviations per sample and axis (m/s, rad/s).
    pub(crate) fn new(velocity_std_mps: f64, gyro_std_radps: f64) -> Self {
        ImuNoise {
            velocity_std_mps,
            gyro_std_radps,
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }

    /// Changes the deviations (m/s, rad/s); the random stream goes on.
    pub(crate) fn set_std(&mut self, velocity_std_mps: f64, gyro_std_radps: f64) {
        self.velocity_std_mps = velocity_std_mps;
        self.gyro_std_radps = gyro_std_radps;
    }
}

impl ImuStage for ImuNoise {
    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9E37_79B9_7F4A_7C15);
    }

    #[inline]
    fn apply(&mut self, mut s: ImuSample) -> ImuSample {
        if self.velocity_std_mps > 0.0 {
            s.velocity += gaussian3(&mut self.rng) * self.velocity_std_mps;
        }
        if self.gyro_std_radps > 0.0 {
            s.gyro += gaussian3(&mut self.rng) * self.gyro_std_radps;
        }
        s
    }
}

/// The timing pool's filter (eq. 10-11) over velocity and gyro: sees every sample of an RL step and
/// passes it on unchanged; its [`value`](Self::value) at the end of the step is the observation's.
#[derive(Debug, Clone, Default)]
pub(crate) struct ClusterMean<F> {
    velocity: F,
    gyro: F,
}

impl<F: ClusterFilter> ClusterMean<F> {
    /// The filtered velocity and gyro of the samples since the step began (each zero if none).
    pub(crate) fn value(&self) -> ImuSample {
        ImuSample {
            velocity: value_or_zero(&self.velocity),
            gyro: value_or_zero(&self.gyro),
        }
    }
}

impl<F: ClusterFilter> ImuStage for ClusterMean<F> {
    fn reset(&mut self, _: u64) {
        self.begin_step();
    }

    #[inline]
    fn begin_step(&mut self) {
        self.velocity.reset();
        self.gyro.reset();
    }

    #[inline]
    fn apply(&mut self, s: ImuSample) -> ImuSample {
        self.velocity.push(s.velocity);
        self.gyro.push(s.gyro);
        s
    }
}

fn value_or_zero<F: ClusterFilter>(f: &F) -> Vector3<f64> {
    if f.count() > 0 {
        f.value()
    } else {
        Vector3::zeros()
    }
}

/// The env's IMU pipeline: latency, noise and cluster filter for the observation, and the filter of
/// the true velocity for the reward.
#[derive(Debug, Clone)]
pub(crate) struct ImuPipeline<F> {
    spec: ImuNoiseSpec,
    true_velocity: F,
    latency: ImuLatency,
    noise: ImuNoise,
    filter: ClusterMean<F>,
}

impl<F: ClusterFilter + Default> ImuPipeline<F> {
    /// The pipeline of an IMU spec.
    pub(crate) fn new(spec: ImuNoiseSpec) -> Self {
        ImuPipeline {
            spec,
            true_velocity: F::default(),
            latency: ImuLatency::new(spec.latency_steps),
            noise: ImuNoise::new(spec.velocity_std_mps, spec.gyro_std_radps),
            filter: ClusterMean::default(),
        }
    }
}

impl<F: ClusterFilter> ImuPipeline<F> {
    /// The IMU spec in effect.
    pub(crate) fn spec(&self) -> ImuNoiseSpec {
        self.spec
    }

    /// Changes latency and noise at once; stored samples and the random stream stay.
    pub(crate) fn configure(&mut self, spec: ImuNoiseSpec) {
        self.spec = spec;
        self.latency.set_steps(spec.latency_steps);
        self.noise
            .set_std(spec.velocity_std_mps, spec.gyro_std_radps);
    }

    /// Start of an episode (clears the filters and the delay line, seeds the noise).
    pub(crate) fn reset(&mut self, seed: u64) {
        self.true_velocity.reset();
        self.filter.reset(seed);
        self.noise.reset(seed);
        self.latency.reset(seed);
    }

    /// Start of an RL step (clears the filters).
    #[inline]
    pub(crate) fn begin_step(&mut self) {
        self.filter.begin_step();
        self.true_velocity.reset();
    }

    /// One physics step's true sample.
    #[inline(always)]
    pub(crate) fn push(&mut self, sample: ImuSample) {
        self.true_velocity.push(sample.velocity);
        let s = self.latency.apply(sample);
        let s = self.noise.apply(s);
        self.filter.apply(s);
    }

    /// The observation's filtered velocity and gyro since the step began (zero if no sample).
    pub(crate) fn observed(&self) -> ImuSample {
        self.filter.value()
    }

    /// The filter values as they are (the filter's own value without samples).
    pub(crate) fn observed_raw(&self) -> ImuSample {
        ImuSample {
            velocity: self.filter.velocity.value(),
            gyro: self.filter.gyro.value(),
        }
    }

    /// Cluster mean of the true velocity since the step began (m/s; zero if no sample).
    pub(crate) fn true_velocity(&self) -> Vector3<f64> {
        value_or_zero(&self.true_velocity)
    }
}

/// A fixed-capacity delay line of IMU samples (no allocation).
#[derive(Debug, Clone, Copy)]
struct DelayLine {
    buf: [(Vector3<f64>, Vector3<f64>); MAX_IMU_LATENCY_STEPS as usize + 1],
    len: usize,
    head: usize,
}

impl Default for DelayLine {
    fn default() -> Self {
        DelayLine {
            buf: [(Vector3::zeros(), Vector3::zeros()); MAX_IMU_LATENCY_STEPS as usize + 1],
            len: 0,
            head: 0,
        }
    }
}

impl DelayLine {
    fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
    }

    /// Stores a sample and returns the one `latency` samples older (the oldest while filling up).
    #[inline]
    fn push(
        &mut self,
        v: Vector3<f64>,
        g: Vector3<f64>,
        latency: u32,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let cap = self.buf.len();
        self.buf[self.head] = (v, g);
        self.len = (self.len + 1).min(cap);
        let lag = (latency as usize).min(self.len - 1);
        let idx = (self.head + cap - lag) % cap;
        self.head = (self.head + 1) % cap;
        self.buf[idx]
    }
}

/// Three independent standard normal numbers (Box-Muller).
fn gaussian3(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let mut n = || {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    };
    Vector3::new(n(), n(), n())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::IncrementalMean;

    fn s(v: f64) -> ImuSample {
        ImuSample {
            velocity: Vector3::new(v, 0.0, 0.0),
            gyro: Vector3::new(0.0, 0.0, -v),
        }
    }

    #[test]
    fn latency_gives_the_oldest_sample_while_filling_up() {
        let mut late = ImuLatency::new(2);
        late.reset(0);
        let out: Vec<f64> = (1..=5)
            .map(|k| late.apply(s(f64::from(k))).velocity.x)
            .collect();
        assert_eq!(out, [1.0, 1.0, 1.0, 2.0, 3.0]);
        let mut none = ImuLatency::new(0);
        assert_eq!(none.apply(s(4.0)), s(4.0));
    }

    #[test]
    fn noise_is_seeded_and_zero_deviations_draw_nothing() {
        let mut a = ImuNoise::new(0.1, 0.0);
        let mut b = ImuNoise::new(0.1, 0.0);
        a.reset(3);
        b.reset(3);
        let (x, y) = (a.apply(s(1.0)), b.apply(s(1.0)));
        assert_eq!(x, y);
        assert_ne!(x.velocity, s(1.0).velocity);
        assert_eq!(x.gyro, s(1.0).gyro, "no gyro noise");
        let mut quiet = ImuNoise::new(0.0, 0.0);
        quiet.reset(3);
        assert_eq!(quiet.apply(s(1.0)), s(1.0));
    }

    #[test]
    fn the_pipeline_delays_and_filters_the_observation_but_not_the_truth() {
        let mut p = ImuPipeline::<IncrementalMean>::new(ImuNoiseSpec {
            latency_steps: 1,
            ..ImuNoiseSpec::default()
        });
        p.reset(0);
        assert_eq!(
            p.observed(),
            ImuSample {
                velocity: Vector3::zeros(),
                gyro: Vector3::zeros()
            }
        );
        for k in 1..=4 {
            p.push(s(f64::from(k)));
        }
        // Observed: 1, 1, 2, 3 (one step late); truth: 1, 2, 3, 4.
        assert_eq!(p.observed().velocity.x, 1.75);
        assert_eq!(p.observed().gyro.z, -1.75);
        assert_eq!(p.true_velocity().x, 2.5);
        p.begin_step();
        assert_eq!(p.true_velocity(), Vector3::zeros());
        p.push(s(5.0));
        assert_eq!((p.observed().velocity.x, p.true_velocity().x), (4.0, 5.0));
    }
}
