//! The hierarchical mapping of eq. 2-7: gait phase, predefined foot curve, polar radius scaled by
//! the action, inverse kinematics, motor clipping and the transmission to joint targets.
//!
//! # Foot curve orientation
//! Eq. 7 writes `y = C_y + rho cos(theta)`, `z = C_z + rho sin(theta)` with the paper's `y` pointing
//! *backwards* (the authors' robot walks along `-y`). In REP 103 leg coordinates (`x` forward) this
//! is `x = C_x - rho cos(theta)`: the swing half `theta in [0, pi)` lifts the foot and carries it
//! forward, the stance half `[pi, 2 pi)` pushes it backwards below the centre, which drives the
//! body forward.
//!
//! ```
//! use rat_core::mapping::ActionMapper;
//! use rat_core::spec::{EnvSpec, RobotSpec};
//!
//! let mapper = ActionMapper::new(&RobotSpec::shipped(), &EnvSpec::shipped()).unwrap();
//! // a = 1 on every leg reproduces the predefined curve; joint targets in rad.
//! let out = mapper.map(0, [1.0; 4]).unwrap();
//! assert_eq!(out.clipped, 0);
//! assert!(out.targets.iter().all(|q| q.is_finite()));
//! ```

use crate::cluster::TimeCluster;
use crate::error::{KinematicsError, SpecError};
use crate::kinematics::{
    IkParams4, IkParamsN, JointAngles, LegGeometry, MotorSignals, PlanePoint, clip_motors, solve4,
};
use crate::leg::{Leg, NUM_JOINTS};
use crate::model::Mechanism;
use crate::spec::{CurveSpec, CurveTiming, EnvSpec, RobotSpec, TiltPivot};
use std::f64::consts::PI;

mod kernel;

pub use kernel::{KernelUnavailable, SimdKernel};

/// Gait steps per call of [`ActionMapper::map_steps`].
pub const STEP_BATCH: usize = 4;

/// One predefined closed foot curve (the boundary `B(theta)` of eq. 2) with its tilt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionCurve {
    centre: PlanePoint,
    half_length: f64,
    swing_height: f64,
    stance_depth: f64,
    cos_tilt: f64,
    sin_tilt: f64,
    timing: CurveTiming,
    pivot: TiltPivot,
}

impl MotionCurve {
    /// The curve of a spec, with the timing and tilt pivot of its [`CurvesSpec`](crate::spec::CurvesSpec).
    pub(crate) fn new(spec: &CurveSpec, timing: CurveTiming, pivot: TiltPivot) -> Self {
        let (s, c) = spec.tilt_deg.to_radians().sin_cos();
        MotionCurve {
            centre: PlanePoint::new(spec.centre_m[0], spec.centre_m[1]),
            half_length: spec.half_length_m,
            swing_height: spec.swing_height_m,
            stance_depth: spec.stance_depth_m,
            cos_tilt: c,
            sin_tilt: s,
            timing,
            pivot,
        }
    }

    /// Motion centre relative to the hip (m): `C`, turned by the tilt when the tilt turns about
    /// the hip.
    pub fn centre(&self) -> PlanePoint {
        match self.pivot {
            TiltPivot::Centre => self.centre,
            TiltPivot::Hip => self.tilt(self.centre.x, self.centre.z),
        }
    }

    /// The tilt as a rotation about `+y` of a leg-plane vector.
    #[inline]
    fn tilt(&self, x: f64, z: f64) -> PlanePoint {
        PlanePoint::new(
            x * self.cos_tilt + z * self.sin_tilt,
            -x * self.sin_tilt + z * self.cos_tilt,
        )
    }

    /// The target's offset from [`centre`](Self::centre) at `a = 1` for phase `theta`: unit
    /// direction and length (m). Polar timing: eq. 7's `B(theta)` along the polar angle; parametric
    /// timing: the half-ellipse point of parametric angle `theta`.
    pub(crate) fn offset(&self, theta: f64) -> (PlanePoint, f64) {
        match self.timing {
            CurveTiming::Polar => (self.direction(theta), self.boundary_radius(theta)),
            CurveTiming::Parametric => {
                let (s, c) = theta.sin_cos();
                let r = if s >= 0.0 {
                    self.swing_height
                } else {
                    self.stance_depth
                };
                let (x, z) = (-self.half_length * c, r * s);
                let n = x.hypot(z);
                (self.tilt(x / n, z / n), n)
            }
        }
    }

    /// `B(theta)`: polar radius of the untilted curve at phase `theta` (m): the half-ellipse with
    /// semi-axes `(half_length, swing_height)` for `sin(theta) >= 0`, `(half_length, stance_depth)`
    /// otherwise.
    pub(crate) fn boundary_radius(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        let b = if s >= 0.0 {
            self.swing_height
        } else {
            self.stance_depth
        };
        let a = self.half_length;
        a * b / ((b * c).powi(2) + (a * s).powi(2)).sqrt()
    }

    /// Unit direction of phase `theta` from the centre after the tilt, in leg coordinates.
    pub(crate) fn direction(&self, theta: f64) -> PlanePoint {
        let (s, c) = theta.sin_cos();
        let (x, z) = (-c, s);
        PlanePoint::new(
            x * self.cos_tilt + z * self.sin_tilt,
            -x * self.sin_tilt + z * self.cos_tilt,
        )
    }

    /// Eq. 4 and 7 (or the authors' parametric timing): the foot target for phase `theta` and
    /// ratio `a` (m).
    pub fn point(&self, theta: f64, a: f64) -> PlanePoint {
        let (d, r) = self.offset(theta);
        let rho = a * r;
        let c = self.centre();
        PlanePoint::new(c.x + rho * d.x, c.z + rho * d.z)
    }
}

/// Gait phase of eq. 5 at physics step `k` of the gait for a leg with offset `phi` (cycles).
pub(crate) fn phase(k: u64, steps_per_cycle: u32, phi: f64) -> f64 {
    let n = u64::from(steps_per_cycle);
    let frac = (k % n) as f64 / n as f64 + phi;
    2.0 * PI * (frac - frac.floor())
}

/// Precomputed per-step entries of one leg's curve: unit direction and scaled boundary radius.
#[derive(Debug, Clone, Copy, PartialEq)]
struct CurveSample {
    dir_x: f64,
    dir_z: f64,
    radius: f64,
}

#[derive(Debug, Clone)]
struct LegMapper {
    geometry: LegGeometry,
    curve: MotionCurve,
}

/// Output of [`ActionMapper::map`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Mapped {
    /// Joint targets in the crate-wide joint order (rad).
    pub targets: [f64; NUM_JOINTS],
    /// Motor signals after clipping to the command range (rad), per leg.
    pub motors: [MotorSignals; 4],
    /// Foot targets in each leg's plane (m).
    pub feet: [PlanePoint; 4],
    /// How many of the 8 motor signals were clipped (eq. 1).
    pub clipped: u32,
}

/// Maps a 4-D action and the gait step to the 8 joint targets of the rigid twin.
///
/// Allocation-free per call: the phase, curve direction and boundary radius of every physics step
/// of the cycle are tabulated at construction, so a call costs four closed-form IK solutions. The
/// kernel runs the four legs (and, in [`map_steps`](Self::map_steps), several steps) in SIMD
/// lanes, with AVX where the CPU has it ([`SimdKernel`]); every kernel gives the bits of
/// [`map_reference`](Self::map_reference).
#[derive(Debug, Clone)]
pub struct ActionMapper {
    legs: [LegMapper; 4],
    /// One row per physics step of the cycle: the four legs' curve samples, phase offsets included.
    rows: Vec<[CurveSample; 4]>,
    /// Motion centres `(x, z)` of the four legs (m).
    centres: [PlanePoint; 4],
    ik: IkParams4,
    /// [`ik`](Self::ik) in the four lanes of the single-step kernel.
    ik_step: IkParamsN<[f64; 4]>,
    /// [`ik`](Self::ik) tiled over the lanes of a batch of [`STEP_BATCH`] steps.
    ik_batch: IkParamsN<[f64; 4 * STEP_BATCH]>,
    cluster: TimeCluster,
    command_range: (f64, f64),
    radius_scale: f64,
    /// What the servo targets are: joint angles (rigid twin) or motor angles (faithful twin).
    mechanism: Mechanism,
    /// Motor angle m1 per unit of the paper's motor signal `q1` (faithful twin): `-1` front, `+1`
    /// hind (m1 turns the thigh about `+y`, `q1` is the front thigh's forward swing and the hind
    /// thigh's backward one).
    m1_per_q1: [f64; 4],
    /// Which compilation of the per-step kernel runs (same bits, different speed).
    kernel: SimdKernel,
}

impl ActionMapper {
    /// Builds the mapper and checks that the curves can be reached for every `a` in `[0, 1]`.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] when a spec is invalid, the timing gives no whole cluster, or a curve
    /// point at `a = 1` is out of the leg's reach.
    pub fn new(robot: &RobotSpec, env: &EnvSpec) -> Result<ActionMapper, SpecError> {
        let cluster = env
            .gait
            .time_cluster(robot.simulation.timestep_s)
            .map_err(|e| {
                SpecError::invalid(
                    "env",
                    "gait.timing",
                    format!("{:?}", env.gait.timing),
                    e.to_string(),
                )
            })?;
        let n = cluster.steps_per_cycle();
        let scale = env.curves.radius_scale;
        let mut legs = Vec::with_capacity(4);
        let mut rows = vec![
            [CurveSample {
                dir_x: 0.0,
                dir_z: 0.0,
                radius: 0.0
            }; 4];
            n as usize
        ];
        for leg in Leg::ALL {
            let geometry = robot.geometry(leg)?;
            let curve = MotionCurve::new(
                env.curves.of(leg.kind()),
                env.curves.timing,
                env.curves.tilt_about,
            );
            let phi = env.gait.phase_offsets[leg.index()];
            let table: Vec<CurveSample> = (0..n)
                .map(|k| {
                    let th = phase(u64::from(k), n, phi);
                    let (d, r) = curve.offset(th);
                    CurveSample {
                        dir_x: d.x,
                        dir_z: d.z,
                        radius: scale * r,
                    }
                })
                .collect();
            for (k, s) in table.iter().enumerate() {
                let c = curve.centre();
                for a in [0.0, 1.0] {
                    let p =
                        PlanePoint::new(c.x + a * s.radius * s.dir_x, c.z + a * s.radius * s.dir_z);
                    if let Err(e) = geometry.inverse(p) {
                        return Err(SpecError::invalid(
                            "env",
                            format!("curves.{}", leg.kind()),
                            format!("step {k} of the cycle, a = {a}"),
                            e.to_string(),
                        ));
                    }
                }
            }
            for (row, s) in rows.iter_mut().zip(&table) {
                row[leg.index()] = *s;
            }
            legs.push(LegMapper { geometry, curve });
        }
        let legs: [LegMapper; 4] = legs.try_into().expect("four legs");
        let [lo, hi] = robot.servo.command_range_rad;
        let centres = Leg::ALL.map(|l| legs[l.index()].curve.centre());
        let ik = IkParams4::new([0, 1, 2, 3].map(|i| legs[i].geometry.ik_params()));
        Ok(ActionMapper {
            legs,
            rows,
            centres,
            ik_step: IkParamsN::tile(&ik),
            ik_batch: IkParamsN::tile(&ik),
            ik,
            cluster,
            command_range: (lo, hi),
            radius_scale: scale,
            mechanism: if robot.faithful.is_some() {
                Mechanism::Tendon
            } else {
                Mechanism::Rigid
            },
            m1_per_q1: Leg::ALL.map(|l| match l.kind() {
                crate::leg::LegKind::Front => -1.0,
                crate::leg::LegKind::Hind => 1.0,
            }),
            kernel: SimdKernel::detect(),
        })
    }

    /// The time-cluster layout.
    pub fn cluster(&self) -> TimeCluster {
        self.cluster
    }

    /// Leg geometry of `leg`.
    pub fn geometry(&self, leg: Leg) -> &LegGeometry {
        &self.legs[leg.index()].geometry
    }

    /// Foot curve of `leg`.
    pub fn curve(&self, leg: Leg) -> &MotionCurve {
        &self.legs[leg.index()].curve
    }

    /// Motor command range `(low, high)` (rad).
    pub fn command_range(&self) -> (f64, f64) {
        self.command_range
    }

    /// The radius scale applied on top of `a_t B(theta)`.
    pub fn radius_scale(&self) -> f64 {
        self.radius_scale
    }

    /// Foot target of `leg` at gait step `k` (physics steps since the gait started) for ratio `a` (m).
    #[inline]
    pub fn foot_target(&self, leg: Leg, k: u64, a: f64) -> PlanePoint {
        let s = self.rows[(k % self.rows.len() as u64) as usize][leg.index()];
        let c = self.centres[leg.index()];
        let r = a * s.radius;
        PlanePoint::new(c.x + r * s.dir_x, c.z + r * s.dir_z)
    }

    /// Joint targets for gait step `k` and action `a` (one ratio per leg, in `[0, 1]`).
    ///
    /// # Errors
    /// [`KinematicsError`] if a foot target is unreachable; for ratios in `[0, 1]` this cannot
    /// happen (checked at construction), so an error means the caller passed a ratio outside it.
    #[inline]
    pub fn map(&self, k: u64, a: [f64; 4]) -> Result<Mapped, KinematicsError> {
        let mut out = Mapped {
            targets: [0.0; NUM_JOINTS],
            motors: [MotorSignals::default(); 4],
            feet: [PlanePoint::default(); 4],
            clipped: 0,
        };
        self.map_into(k, a, &mut out)?;
        Ok(out)
    }

    /// [`map`](Self::map) into a caller's buffer (the env's hot path: no copy of the result).
    /// `out.clipped` is overwritten, not added to.
    ///
    /// # Errors
    /// As [`map`](Self::map); `out` is then partly written.
    #[inline]
    pub fn map_into(&self, k: u64, a: [f64; 4], out: &mut Mapped) -> Result<(), KinematicsError> {
        self.run_kernel::<1, [f64; 4]>(&self.ik_step, k, a, std::array::from_mut(out))
    }

    /// [`map`](Self::map) for the [`STEP_BATCH`] consecutive gait steps `k0, k0 + 1, ...` with the
    /// same action (an RL step holds its action for `n_step` physics steps): `out[b]` is
    /// `map(k0 + b, a)` bit for bit, at a fraction of the cost, because the steps' long
    /// dependency chains run interleaved in the SIMD lanes.
    ///
    /// # Errors
    /// As [`map`](Self::map), for the first step with an unreachable target; the steps before it
    /// are written.
    #[inline]
    pub fn map_steps(
        &self,
        k0: u64,
        a: [f64; 4],
        out: &mut [Mapped; STEP_BATCH],
    ) -> Result<(), KinematicsError> {
        self.run_kernel::<STEP_BATCH, [f64; 4 * STEP_BATCH]>(&self.ik_batch, k0, a, out)
    }

    /// [`map`](Self::map) by the reference kernel: the plain lane loop of the baseline
    /// instruction set, one leg after the other for clipping and the servo targets. Gives the
    /// same bits as [`map`](Self::map) (tested); kept as the bench's baseline and the tests'
    /// reference.
    ///
    /// # Errors
    /// As [`map`](Self::map).
    pub fn map_reference(&self, k: u64, a: [f64; 4]) -> Result<Mapped, KinematicsError> {
        let mut out = Mapped::default();
        self.map_into_reference(k, a, &mut out)?;
        Ok(out)
    }

    /// The reference kernel of [`map_reference`](Self::map_reference).
    #[inline(never)]
    fn map_into_reference(
        &self,
        k: u64,
        a: [f64; 4],
        out: &mut Mapped,
    ) -> Result<(), KinematicsError> {
        let row = &self.rows[(k % self.rows.len() as u64) as usize];
        out.clipped = 0;
        // The four legs at once, lane by lane (SIMD).
        let mut x = [0.0; 4];
        let mut z = [0.0; 4];
        for i in 0..4 {
            let r = a[i] * row[i].radius;
            x[i] = self.centres[i].x + r * row[i].dir_x;
            z[i] = self.centres[i].z + r * row[i].dir_z;
            out.feet[i] = PlanePoint::new(x[i], z[i]);
        }
        let solved = solve4(&self.ik, x, z);
        let (lo, hi) = self.command_range;
        for leg in Leg::ALL {
            let i = leg.index();
            if !solved.ok[i] {
                // Reproduce the typed error of the scalar solver.
                self.legs[i].geometry.inverse(out.feet[i])?;
            }
            let (m, n) = clip_motors(
                MotorSignals {
                    q1: solved.q1[i],
                    q2: solved.q2[i],
                },
                lo,
                hi,
            );
            let (hip, knee) = match self.mechanism {
                Mechanism::Tendon => (self.m1_per_q1[i] * m.q1, m.q2),
                Mechanism::Rigid if n == 0 => (solved.hip[i], solved.knee[i]),
                Mechanism::Rigid => {
                    let j = self.legs[i].geometry.motors_to_joints(m).joints;
                    (j.hip, j.knee)
                }
            };
            out.targets[2 * i] = hip;
            out.targets[2 * i + 1] = knee;
            out.motors[i] = m;
            out.clipped += n;
        }
        Ok(())
    }

    /// Joint targets that put every foot at its motion centre (the standing pose).
    ///
    /// # Errors
    /// [`KinematicsError`] if a centre is unreachable (prevented by [`new`](Self::new)).
    pub fn stand(&self) -> Result<Mapped, KinematicsError> {
        let mut out = Mapped {
            targets: [0.0; NUM_JOINTS],
            motors: [MotorSignals::default(); 4],
            feet: [PlanePoint::default(); 4],
            clipped: 0,
        };
        for leg in Leg::ALL {
            let p = self.legs[leg.index()].curve.centre();
            out.feet[leg.index()] = p;
            self.solve_into(leg, p, &mut out)?;
        }
        Ok(out)
    }

    #[inline]
    fn solve_into(&self, leg: Leg, p: PlanePoint, out: &mut Mapped) -> Result<(), KinematicsError> {
        let i = leg.index();
        let g = &self.legs[i].geometry;
        let sol = g.inverse(p)?;
        let (m, n) = clip_motors(sol.motors, self.command_range.0, self.command_range.1);
        let t = self.servo_targets(i, m, if n == 0 { Some(sol.joints) } else { None });
        out.targets[2 * i] = t[0];
        out.targets[2 * i + 1] = t[1];
        out.motors[i] = m;
        out.clipped += n;
        Ok(())
    }

    /// Joint targets from 8 raw motor signals (the joint action space): clip (eq. 1), then the
    /// transmission. Returns the targets and the number of clipped signals.
    #[inline]
    pub fn motors_to_targets(&self, motors: &[f64; NUM_JOINTS]) -> ([f64; NUM_JOINTS], u32) {
        let mut targets = [0.0; NUM_JOINTS];
        let mut clipped = 0;
        for leg in Leg::ALL {
            let i = leg.index();
            let (m, n) = clip_motors(
                MotorSignals {
                    q1: motors[2 * i],
                    q2: motors[2 * i + 1],
                },
                self.command_range.0,
                self.command_range.1,
            );
            clipped += n;
            let t = self.servo_targets(i, m, None);
            targets[2 * i] = t[0];
            targets[2 * i + 1] = t[1];
        }
        (targets, clipped)
    }

    /// The two servo targets of leg `i` for clipped motor signals `m`: joint angles through the
    /// transmission (rigid twin; `joints` when already known) or the motor angles (faithful twin).
    #[inline]
    fn servo_targets(&self, i: usize, m: MotorSignals, joints: Option<JointAngles>) -> [f64; 2] {
        match self.mechanism {
            Mechanism::Tendon => [self.m1_per_q1[i] * m.q1, m.q2],
            Mechanism::Rigid => {
                let j = joints.unwrap_or_else(|| self.legs[i].geometry.motors_to_joints(m).joints);
                [j.hip, j.knee]
            }
        }
    }

    /// What the servo targets of this mapper are.
    pub fn mechanism(&self) -> Mechanism {
        self.mechanism
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::leg::LegKind;
    use crate::spec::CurvesSpec;

    fn mapper() -> ActionMapper {
        ActionMapper::new(&RobotSpec::shipped(), &EnvSpec::shipped()).unwrap()
    }

    #[test]
    fn a_one_reproduces_the_predefined_curve() {
        let m = mapper();
        let n = m.cluster().steps_per_cycle() as u64;
        for leg in Leg::ALL {
            for k in 0..n {
                let p = m.foot_target(leg, k, 1.0);
                let c = m.curve(leg).centre();
                // Undo the tilt and check the point lies on the half-ellipse.
                let spec = EnvSpec::shipped();
                let cs = spec.curves.of(leg.kind());
                let (s, co) = cs.tilt_deg.to_radians().sin_cos();
                let (dx, dz) = (p.x - c.x, p.z - c.z);
                let (x, z) = (dx * co - dz * s, dx * s + dz * co);
                let b = if z >= 0.0 {
                    cs.swing_height_m
                } else {
                    cs.stance_depth_m
                };
                let e = (x / cs.half_length_m).powi(2) + (z / b).powi(2);
                assert!((e - 1.0).abs() < 1e-9, "{leg} k={k}: {e}");
            }
        }
    }

    #[test]
    fn whole_curve_lies_inside_the_motor_range() {
        let m = mapper();
        let (lo, hi) = m.command_range();
        let n = m.cluster().steps_per_cycle() as u64;
        for leg in Leg::ALL {
            for k in 0..n {
                for a in [0.0, 0.25, 0.5, 0.75, 1.0] {
                    let p = m.foot_target(leg, k, a);
                    let s = m.geometry(leg).inverse(p).unwrap();
                    for q in [s.motors.q1, s.motors.q2] {
                        assert!(q > lo && q < hi, "{leg} k={k} a={a}: {q}");
                    }
                }
            }
            // Also a fine sweep of the continuous curve, not just the tabulated steps.
            for i in 0..10_000 {
                let th = 2.0 * PI * i as f64 / 10_000.0;
                let p = m.curve(leg).point(th, 1.0);
                let s = m.geometry(leg).inverse(p).unwrap();
                assert!(
                    s.motors.q1.abs() < hi && s.motors.q2.abs() < hi,
                    "{leg} theta={th}"
                );
            }
        }
        assert_eq!(m.map(17, [1.0; 4]).unwrap().clipped, 0);
    }

    #[test]
    fn stance_pushes_the_body_forward() {
        // In stance the foot is on the lower half and moves backwards relative to the hip, so a
        // foot fixed to the ground carries the hip (and body) forwards.
        let m = mapper();
        for leg in Leg::ALL {
            let c = m.curve(leg);
            let mut prev = c.point(PI, 1.0);
            for i in 1..=100 {
                let th = PI + PI * i as f64 / 100.0;
                let p = c.point(th, 1.0);
                assert!(p.x < prev.x, "{leg}: foot must move backwards in stance");
                prev = p;
            }
            // Swing lifts the foot above the stance line and moves it forward.
            let top = c.point(PI / 2.0, 1.0);
            let bottom = c.point(1.5 * PI, 1.0);
            assert!(top.z > c.centre().z && bottom.z < c.centre().z);
            assert!(c.point(0.9 * PI, 1.0).x > c.point(0.1 * PI, 1.0).x);
        }
    }

    #[test]
    fn trot_pairs_diagonal_legs() {
        let m = mapper();
        for k in [0u64, 50, 200] {
            let lf = m.foot_target(Leg::LF, k, 1.0);
            let rh = m.foot_target(Leg::RH, k, 1.0);
            let rf = m.foot_target(Leg::RF, k, 1.0);
            // Same phase, different curves: compare directions from the centre (tilt aside) via x sign.
            let dlf = lf.x - m.curve(Leg::LF).centre().x;
            let drh = rh.x - m.curve(Leg::RH).centre().x;
            let drf = rf.x - m.curve(Leg::RF).centre().x;
            assert!(dlf * drh >= -1e-4, "LF and RH move together");
            assert!(dlf * drf <= 1e-4, "LF and RF are half a cycle apart");
        }
    }

    #[test]
    fn paper_text_curve_is_clipped_not_rejected() {
        let mut env = EnvSpec::shipped();
        env.curves = CurvesSpec::paper_text();
        let m = ActionMapper::new(&RobotSpec::shipped(), &env).unwrap();
        let n = m.cluster().steps_per_cycle() as u64;
        let clipped: u32 = (0..n).map(|k| m.map(k, [1.0; 4]).unwrap().clipped).sum();
        assert!(
            clipped > 0,
            "the 9 cm / 1.5 cm curve exceeds the hind motor range somewhere"
        );
    }

    #[test]
    fn stand_pose_puts_feet_at_centres() {
        let m = mapper();
        let s = m.stand().unwrap();
        for leg in Leg::ALL {
            let g = m.geometry(leg);
            let j = crate::kinematics::JointAngles {
                hip: s.targets[2 * leg.index()],
                knee: s.targets[2 * leg.index() + 1],
            };
            let p = g.foot_from_joints(j);
            let c = m.curve(leg).centre();
            assert!((p.x - c.x).abs() < 1e-12 && (p.z - c.z).abs() < 1e-12);
            let expected_z = if leg.kind() == LegKind::Front {
                -0.045
            } else {
                -0.05
            };
            assert_eq!(c.z, expected_z);
        }
    }

    #[test]
    fn motor_signals_are_clipped_to_the_command_range() {
        let m = mapper();
        let (t, n) = m.motors_to_targets(&[3.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3.0, 0.0]);
        assert_eq!(n, 2);
        assert!(
            (t[0] + 1.57).abs() < 1e-12,
            "front hip = -q1 clipped: {}",
            t[0]
        );
        assert!(
            (t[6] + 1.57).abs() < 1e-12,
            "hind hip = q1 (negated signals) clipped: {}",
            t[6]
        );
    }

    #[test]
    fn four_leg_loop_equals_the_scalar_solver_bit_for_bit() {
        let m = mapper();
        for k in 0..376u64 {
            let a = [0.3 + 0.7 * (k as f64 / 376.0), 1.0, 0.5, 0.0];
            let out = m.map(k, a).unwrap();
            for leg in Leg::ALL {
                let i = leg.index();
                let s = m
                    .geometry(leg)
                    .inverse(m.foot_target(leg, k, a[i]))
                    .unwrap();
                assert_eq!(out.targets[2 * i].to_bits(), s.joints.hip.to_bits());
                assert_eq!(out.targets[2 * i + 1].to_bits(), s.joints.knee.to_bits());
                assert_eq!(out.motors[i], s.motors);
            }
        }
    }

    #[test]
    fn phase_wraps() {
        assert!((phase(188, 376, 0.5) - 0.0).abs() < 1e-12);
        assert!((phase(94, 376, 0.0) - PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn parametric_timing_tilted_about_the_hip_is_the_authors_curve() {
        // docs/authors-model.md section 11: target = Rot(tilt) (C + a (-Rx cos t, R sin t)) about
        // the hip; the tilted centres are front (+1.6, -45.0) mm and hind (-4.4, -49.8) mm.
        let robot = RobotSpec::faithful();
        let env = EnvSpec::faithful();
        let m = ActionMapper::new(&robot, &env).unwrap();
        let f = m.curve(Leg::LF).centre();
        assert!(
            (f.x - 0.00157).abs() < 5e-5 && (f.z + 0.04497).abs() < 5e-5,
            "{f:?}"
        );
        let h = m.curve(Leg::LH).centre();
        assert!(
            (h.x + 0.00436).abs() < 5e-5 && (h.z + 0.04981).abs() < 5e-5,
            "{h:?}"
        );
        let n = u64::from(m.cluster().steps_per_cycle());
        for leg in Leg::ALL {
            let cs = env.curves.of(leg.kind());
            let (s, c) = cs.tilt_deg.to_radians().sin_cos();
            let phi = env.gait.phase_offsets[leg.index()];
            for k in 0..n {
                for a in [0.3, 1.0] {
                    let t = phase(k, n as u32, phi);
                    let r = if t.sin() >= 0.0 {
                        cs.swing_height_m
                    } else {
                        cs.stance_depth_m
                    };
                    let (x, z) = (
                        cs.centre_m[0] - a * cs.half_length_m * t.cos(),
                        cs.centre_m[1] + a * r * t.sin(),
                    );
                    let want = (x * c + z * s, -x * s + z * c);
                    let got = m.foot_target(leg, k, a);
                    assert!(
                        (got.x - want.0).abs() < 1e-12 && (got.z - want.1).abs() < 1e-12,
                        "{leg} {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_faithful_twin_gets_motor_angles_as_servo_targets() {
        let m = ActionMapper::new(&RobotSpec::faithful(), &EnvSpec::faithful()).unwrap();
        assert_eq!(m.mechanism(), Mechanism::Tendon);
        for k in [0, 47, 200] {
            let out = m.map(k, [1.0; 4]).unwrap();
            assert_eq!(out.clipped, 0);
            for leg in Leg::ALL {
                let i = leg.index();
                // m1 turns the thigh about +y (the hip joint angle), m2 is the paper's q2.
                let sol = m.geometry(leg).inverse(out.feet[i]).unwrap();
                assert!((out.targets[2 * i] - sol.joints.hip).abs() < 1e-12, "{leg}");
                assert_eq!(out.targets[2 * i + 1], out.motors[i].q2);
            }
        }
        // The rigid twin keeps joint-angle targets.
        assert_eq!(mapper().mechanism(), Mechanism::Rigid);
    }
}
