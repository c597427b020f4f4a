//! Clearance and posture while trotting: what decides whether a foot meets a 1 cm edge.
//!
//! [`PostureRecorder`] is a [`StepObserver`] that samples every physics step of the gait from the
//! second gait cycle on (the first cycle still carries the transient out of the stand): each foot
//! point's height above the terrain under it (the foot's end point, [`FootModel::tip`]: on the
//! faithful twin the authors' `foot_s` site on the foot capsule's axis), the IMU's height above the
//! terrain, the trunk's pitch and roll, and on a tendon-driven robot each tendon's length past its
//! maximum (from the closed form, the reel angle and the knee angle the engine reports through
//! [`PhysicsBackend::body_poses`]). [`PostureFigures`] reduces the samples to percentiles; it is the
//! `posture` object of `rat-bench rollout --json` and the posture line of `rat-bench gait`.
//!
//! Percentiles are NumPy's default (linear interpolation), as in the authors' reference harness
//! (`scripts/authors_reference.py`), so the figures compare one to one.

use rat_core::backend::PhysicsBackend;
use rat_core::env::{PhysicsStep, StepObserver};
use rat_core::leg::LegKind;
use rat_core::model::{FootModel, RobotModel};
use rat_core::nalgebra::{Isometry3, Point3, Vector3};
use rat_core::scene::CompiledScene;
use rat_core::spec::TerrainSpec;
use serde::Serialize;

/// Samples of one or more episodes' trot (see the [module](self) for what is sampled).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PostureSamples {
    /// IMU height above the terrain under it (m).
    pub imu_z: Vec<f64>,
    /// Foot point heights above the terrain, front legs (LF, RF interleaved, m).
    pub front_z: Vec<f64>,
    /// Foot point heights above the terrain, hind legs (LH, RH interleaved, m).
    pub hind_z: Vec<f64>,
    /// Trunk pitch (rad, nalgebra's Euler angle about `y`).
    pub pitch: Vec<f64>,
    /// Trunk roll (rad).
    pub roll: Vec<f64>,
    /// Tendon length minus its maximum, front legs (m); empty without tendons.
    pub front_ten: Vec<f64>,
    /// Tendon length minus its maximum, hind legs (m); empty without tendons.
    pub hind_ten: Vec<f64>,
}

impl PostureSamples {
    /// Appends `other`'s samples.
    pub fn extend(&mut self, other: &PostureSamples) {
        self.imu_z.extend(&other.imu_z);
        self.front_z.extend(&other.front_z);
        self.hind_z.extend(&other.hind_z);
        self.pitch.extend(&other.pitch);
        self.roll.extend(&other.roll);
        self.front_ten.extend(&other.front_ten);
        self.hind_ten.extend(&other.hind_ten);
    }
}

/// NumPy's default (linear) percentile `p` (0-100) of `x`; NaN for an empty slice.
pub fn percentile(x: &[f64], p: f64) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let r = p.clamp(0.0, 100.0) / 100.0 * (v.len() - 1) as f64;
    let (i, f) = (r.floor() as usize, r - r.floor());
    if i + 1 < v.len() {
        v[i] * (1.0 - f) + v[i + 1] * f
    } else {
        v[i]
    }
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// The 5th, 50th and 95th percentiles of a quantity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// 5th percentile.
    pub p5: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
}

impl Spread {
    fn of(x: &[f64]) -> Spread {
        Spread {
            p5: percentile(x, 5.0),
            p50: percentile(x, 50.0),
            p95: percentile(x, 95.0),
        }
    }
}

/// Mean and spread of a quantity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanSpread {
    /// Mean.
    pub mean: f64,
    /// 5th percentile.
    pub p5: f64,
    /// 95th percentile.
    pub p95: f64,
}

/// Clearance and posture figures of a trot (see the [module](self)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PostureFigures {
    /// Physics steps sampled.
    pub samples: usize,
    /// Front foot points' height above the terrain (m).
    pub front_foot_height_m: Spread,
    /// Hind foot points' height above the terrain (m).
    pub hind_foot_height_m: Spread,
    /// IMU height above the terrain (m).
    pub imu_height_m: MeanSpread,
    /// Trunk pitch (rad).
    pub pitch_rad: Spread,
    /// Trunk roll (rad).
    pub roll_rad: Spread,
    /// Fraction of the samples with a front tendon at or past its maximum length; `None` without
    /// tendons.
    pub front_tendon_at_limit: Option<f64>,
    /// Same for the hind tendons.
    pub hind_tendon_at_limit: Option<f64>,
}

impl PostureFigures {
    /// The figures of `s`; `None` when nothing was sampled (an episode shorter than one cycle).
    pub fn of(s: &PostureSamples) -> Option<PostureFigures> {
        if s.imu_z.is_empty() {
            return None;
        }
        let at = |v: &[f64]| {
            (!v.is_empty()).then(|| v.iter().filter(|x| **x >= 0.0).count() as f64 / v.len() as f64)
        };
        Some(PostureFigures {
            samples: s.imu_z.len(),
            front_foot_height_m: Spread::of(&s.front_z),
            hind_foot_height_m: Spread::of(&s.hind_z),
            imu_height_m: MeanSpread {
                mean: mean(&s.imu_z),
                p5: percentile(&s.imu_z, 5.0),
                p95: percentile(&s.imu_z, 95.0),
            },
            pitch_rad: Spread::of(&s.pitch),
            roll_rad: Spread::of(&s.roll),
            front_tendon_at_limit: at(&s.front_ten),
            hind_tendon_at_limit: at(&s.hind_ten),
        })
    }

    /// One line of text: heights in mm, angles in degrees.
    pub fn describe(&self) -> String {
        let mm = |x: f64| 1e3 * x;
        let mut out = format!(
            "foot height p5/p50/p95 front {:.2}/{:.2}/{:.2} mm, hind {:.2}/{:.2}/{:.2} mm; IMU trot mean {:.2}, p5 {:.2}, p95 {:.2} mm; pitch p5/p95 {:.2}/{:.2} deg; roll p5/p95 {:.2}/{:.2} deg",
            mm(self.front_foot_height_m.p5),
            mm(self.front_foot_height_m.p50),
            mm(self.front_foot_height_m.p95),
            mm(self.hind_foot_height_m.p5),
            mm(self.hind_foot_height_m.p50),
            mm(self.hind_foot_height_m.p95),
            mm(self.imu_height_m.mean),
            mm(self.imu_height_m.p5),
            mm(self.imu_height_m.p95),
            self.pitch_rad.p5.to_degrees(),
            self.pitch_rad.p95.to_degrees(),
            self.roll_rad.p5.to_degrees(),
            self.roll_rad.p95.to_degrees(),
        );
        if let (Some(f), Some(h)) = (self.front_tendon_at_limit, self.hind_tendon_at_limit) {
            out += &format!("; tendon at its limit front {f:.3}, hind {h:.3}");
        }
        out
    }
}

/// What a tendon's stretch is read from: its closed form, the reel joint, the knee's two bodies.
#[derive(Debug, Clone)]
struct TendonProbe {
    closed_form: rat_core::tendon::TendonClosedForm,
    length_max_m: f64,
    reel_joint: usize,
    thigh: usize,
    shank: usize,
    front: bool,
}

/// The posture sampler of one robot on one terrain (see the [module](self)).
#[derive(Debug, Clone)]
pub struct PostureSampler {
    feet: [FootModel; 4],
    tendons: Vec<TendonProbe>,
    terrain: TerrainSpec,
    poses: Vec<Isometry3<f64>>,
    model: RobotModel,
    /// The samples so far.
    pub samples: PostureSamples,
}

impl PostureSampler {
    /// A sampler for `scene`'s robot and terrain.
    pub fn new(scene: &CompiledScene) -> PostureSampler {
        let model = scene.model().clone();
        let tendons = model
            .tendons
            .iter()
            .map(|t| {
                let knee = &model.passive_joints[t.knee_joint];
                TendonProbe {
                    closed_form: t.closed_form,
                    length_max_m: t.length_max_m,
                    reel_joint: t.reel_joint,
                    thigh: knee.parent,
                    shank: knee.child,
                    front: t.leg.kind() == LegKind::Front,
                }
            })
            .collect();
        PostureSampler {
            feet: model.feet,
            tendons,
            terrain: scene.terrain().clone(),
            poses: Vec::with_capacity(model.bodies.len()),
            model,
            samples: PostureSamples::default(),
        }
    }

    /// Samples the backend's state after a physics step whose sensors read `sensors`.
    ///
    /// # Errors
    /// [`BackendError`](rat_core::error::BackendError) when the engine cannot report its bodies'
    /// poses.
    pub fn sample<B: PhysicsBackend + ?Sized>(
        &mut self,
        backend: &mut B,
        sensors: &rat_core::backend::SensorFrame,
    ) -> Result<(), rat_core::error::BackendError> {
        let imu = sensors.imu_position_world;
        let s = &mut self.samples;
        s.imu_z.push(imu.z - self.terrain.height_at(imu.x, imu.y));
        let (roll, pitch, _) = sensors.orientation.euler_angles();
        s.pitch.push(pitch);
        s.roll.push(roll);
        backend.body_poses(&self.model, &mut self.poses)?;
        for f in &self.feet {
            let p: Vector3<f64> = (self.poses[f.body] * Point3::from(f.tip)).coords;
            let h = p.z - self.terrain.height_at(p.x, p.y);
            if f.leg.kind() == LegKind::Front {
                s.front_z.push(h);
            } else {
                s.hind_z.push(h);
            }
        }
        for t in &self.tendons {
            // Every joint turns about +y and the body frames are parallel at zero angles, so the
            // knee angle is the relative rotation's angle about y.
            let r = (self.poses[t.thigh].rotation.inverse() * self.poses[t.shank].rotation)
                .to_rotation_matrix();
            let theta = r[(0, 2)].atan2(r[(0, 0)]);
            let m2 = sensors.joint_positions[t.reel_joint];
            let x = t.closed_form.length_m(m2, theta) - t.length_max_m;
            if t.front {
                s.front_ten.push(x);
            } else {
                s.hind_ten.push(x);
            }
        }
        Ok(())
    }
}

/// The [`StepObserver`] that feeds a [`PostureSampler`] from the second gait cycle on.
#[derive(Debug, Clone)]
pub struct PostureRecorder {
    sampler: PostureSampler,
    /// First physics step sampled (since reset, settling included).
    from_physics_step: u64,
    /// The first error the engine gave when asked for its poses, if any.
    error: Option<rat_core::error::BackendError>,
}

impl PostureRecorder {
    /// A recorder for episodes of `scene`.
    pub fn new(scene: &CompiledScene) -> PostureRecorder {
        PostureRecorder {
            sampler: PostureSampler::new(scene),
            from_physics_step: u64::from(scene.env().episode.settle_steps)
                + u64::from(scene.cluster().steps_per_cycle()),
            error: None,
        }
    }

    /// The figures of the samples since the last reset; `None` when nothing was sampled.
    ///
    /// # Errors
    /// The engine's error if it could not report its bodies' poses during the episode.
    pub fn figures(&self) -> Result<Option<PostureFigures>, rat_core::error::BackendError> {
        match &self.error {
            Some(e) => Err(e.clone()),
            None => Ok(PostureFigures::of(&self.sampler.samples)),
        }
    }

    /// The samples since the last reset.
    pub fn samples(&self) -> &PostureSamples {
        &self.sampler.samples
    }
}

impl<B: PhysicsBackend + ?Sized> StepObserver<B> for PostureRecorder {
    fn on_reset(&mut self, _: u64, _: &rat_core::backend::InitialState) {
        self.sampler.samples = PostureSamples::default();
        self.error = None;
    }

    fn on_physics_step(&mut self, step: &PhysicsStep<'_>, backend: &mut B) {
        if step.rl_step == 0 || step.physics_step < self.from_physics_step || self.error.is_some() {
            return;
        }
        if let Err(e) = self.sampler.sample(backend, step.sensors) {
            self.error = Some(e);
        }
    }
}
