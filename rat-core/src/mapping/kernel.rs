//! The per-physics-step kernel of [`ActionMapper::map`](super::ActionMapper::map): curve lookup,
//! the four legs' closed-form IK in SIMD lanes, motor clipping and the servo targets, compiled
//! once for the x86-64 baseline (SSE2) and once for AVX, chosen at run time.
//!
//! Both compilations run the same IEEE additions, multiplications, divisions and square roots in
//! the same order (no FMA: the AVX build enables `avx` only), so they give the same bits; the
//! tests check it. The kernel is specialised on the [`Mechanism`]: the faithful twin's servo
//! targets are motor angles, so its build never computes the knee's `atan2`.

use super::{ActionMapper, Mapped};
use crate::error::KinematicsError;
use crate::fastmath::{Lanes, fmax, fmin, lanes_n, quad};
use crate::kinematics::{
    IkParamsN, MotorSignals, PlanePoint, knee_n, motor1_n, reach_n, reachable, tendon_n, thigh_n,
};
use crate::model::Mechanism;
use serde::{Deserialize, Serialize};

/// Which compilation of the mapping kernel an [`ActionMapper`] runs. Every kernel gives the same
/// bits; they differ in speed only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SimdKernel {
    /// The target's baseline instruction set (SSE2 on x86-64): runs everywhere.
    Baseline,
    /// 256-bit AVX lanes (x86-64 only, without FMA), chosen at run time when the CPU has AVX.
    Avx,
}

impl SimdKernel {
    /// The fastest kernel this CPU can run: [`Avx`](Self::Avx) when it has AVX, else
    /// [`Baseline`](Self::Baseline).
    pub fn detect() -> SimdKernel {
        if Self::Avx.available() {
            SimdKernel::Avx
        } else {
            SimdKernel::Baseline
        }
    }

    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            SimdKernel::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            SimdKernel::Avx => std::arch::is_x86_feature_detected!("avx"),
            #[cfg(not(target_arch = "x86_64"))]
            SimdKernel::Avx => false,
        }
    }
}

impl std::fmt::Display for SimdKernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SimdKernel::Baseline => "baseline",
            SimdKernel::Avx => "avx",
        })
    }
}

/// A kernel that this CPU cannot run was asked for ([`ActionMapper::with_kernel`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the {kernel} mapping kernel needs a CPU feature this machine lacks")]
pub struct KernelUnavailable {
    /// The kernel asked for.
    pub kernel: SimdKernel,
}

impl ActionMapper {
    /// The kernel this mapper runs ([`SimdKernel::detect`] unless set by
    /// [`with_kernel`](Self::with_kernel)).
    pub fn kernel(&self) -> SimdKernel {
        self.kernel
    }

    /// This mapper running `kernel` instead (same bits, another speed).
    ///
    /// # Errors
    /// [`KernelUnavailable`] when this CPU cannot run `kernel`.
    pub fn with_kernel(mut self, kernel: SimdKernel) -> Result<ActionMapper, KernelUnavailable> {
        if !kernel.available() {
            return Err(KernelUnavailable { kernel });
        }
        self.kernel = kernel;
        Ok(self)
    }

    /// The kernel of [`map_into`](Self::map_into) (`B = 1`, `N = 4`) and
    /// [`map_steps`](Self::map_steps) (`B = STEP_BATCH`), dispatched on the kernel and the
    /// mechanism: the four legs of `B` consecutive physics steps in `N = 4 B` lanes.
    #[inline(always)]
    pub(super) fn run_kernel<const B: usize, L: Lanes>(
        &self,
        p: &IkParamsN<L>,
        k0: u64,
        a: [f64; 4],
        out: &mut [Mapped; B],
    ) -> Result<(), KinematicsError> {
        match (self.kernel, self.mechanism) {
            #[cfg(target_arch = "x86_64")]
            (SimdKernel::Avx, Mechanism::Rigid) => {
                // SAFETY: `kernel` is `Avx` only when `SimdKernel::available` found AVX
                // (`ActionMapper::new` via `detect`, or `with_kernel`).
                unsafe { self.steps_avx::<false, B, L>(p, k0, a, out) }
            }
            #[cfg(target_arch = "x86_64")]
            (SimdKernel::Avx, Mechanism::Tendon) => {
                // SAFETY: as above.
                unsafe { self.steps_avx::<true, B, L>(p, k0, a, out) }
            }
            (_, Mechanism::Rigid) => self.steps::<false, B, L>(p, k0, a, out),
            (_, Mechanism::Tendon) => self.steps::<true, B, L>(p, k0, a, out),
        }
    }

    /// [`steps`](Self::steps) compiled with AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn steps_avx<const TENDON: bool, const B: usize, L: Lanes>(
        &self,
        p: &IkParamsN<L>,
        k0: u64,
        a: [f64; 4],
        out: &mut [Mapped; B],
    ) -> Result<(), KinematicsError> {
        self.steps::<TENDON, B, L>(p, k0, a, out)
    }

    /// The four legs of `B` steps at once, lane by lane (lane `4 b + leg`): `TENDON` is the
    /// mechanism (motor angles as targets, no knee angle needed) known at compile time.
    #[inline(always)]
    fn steps<const TENDON: bool, const B: usize, L: Lanes>(
        &self,
        p: &IkParamsN<L>,
        k0: u64,
        a: [f64; 4],
        out: &mut [Mapped; B],
    ) -> Result<(), KinematicsError> {
        debug_assert_eq!(L::N, 4 * B);
        let first = (k0 % self.rows.len() as u64) as usize;
        // The rows of the B steps, wrapping at the end of the cycle.
        let mut rows = [&self.rows[first]; B];
        let mut j = first;
        for row in rows.iter_mut().skip(1) {
            j = if j + 1 == self.rows.len() { 0 } else { j + 1 };
            *row = &self.rows[j];
        }
        let s = |i: usize| &rows[i / 4][i % 4];
        let (rad, dx, dz): (L, L, L) = (
            lanes_n(|i| s(i).radius),
            lanes_n(|i| s(i).dir_x),
            lanes_n(|i| s(i).dir_z),
        );
        let r: L = lanes_n(|i| a[i % 4] * rad[i]);
        let x: L = lanes_n(|i| self.centres[i % 4].x + r[i] * dx[i]);
        let z: L = lanes_n(|i| self.centres[i % 4].z + r[i] * dz[i]);
        let reach = reach_n(p, x, z);
        if !reachable(p, &reach) {
            return self.fail(first as u64, a, out);
        }
        let psi = thigh_n(p, &reach, x, z);
        let (s1, s2) = (motor1_n(p, psi), tendon_n(p, &reach));
        let (lo, hi) = self.command_range;
        let q1: L = lanes_n(|i| fmin(fmax(s1[i], lo), hi));
        let q2: L = lanes_n(|i| fmin(fmax(s2[i], lo), hi));
        // The servo targets: motor angles (faithful twin, no knee angle needed) or joint angles.
        let (t1, t2): (L, L) = if TENDON {
            (lanes_n(|i| self.m1_per_q1[i % 4] * q1[i]), q2)
        } else {
            (lanes_n(|i| -psi[i]), knee_n(p, &reach))
        };
        for (b, o) in out.iter_mut().enumerate() {
            let l = 4 * b;
            o.feet = quad(|i| PlanePoint::new(x[l + i], z[l + i]));
            o.motors = quad(|i| MotorSignals {
                q1: q1[l + i],
                q2: q2[l + i],
            });
            for i in 0..4 {
                o.targets[2 * i] = t1[l + i];
                o.targets[2 * i + 1] = t2[l + i];
            }
            o.clipped = 0;
        }
        if !L::all(|i| (q1[i] == s1[i]) & (q2[i] == s2[i])) {
            self.clipped::<TENDON>(s1.as_ref(), s2.as_ref(), out);
        }
        Ok(())
    }

    /// Some target is unreachable: the steps one by one through the reference kernel, which
    /// returns the typed error of the first unreachable leg of the first such step.
    #[cold]
    #[inline(never)]
    fn fail(&self, first_row: u64, a: [f64; 4], out: &mut [Mapped]) -> Result<(), KinematicsError> {
        for (b, o) in out.iter_mut().enumerate() {
            self.map_into_reference(first_row + b as u64, a, o)?;
        }
        Ok(())
    }

    /// Some motor signal was clipped: the counts, and for the rigid twin the joint angles the
    /// clipped motors produce (`s1`, `s2`: the unclipped signals, lane `4 b + leg`).
    #[cold]
    #[inline(never)]
    fn clipped<const TENDON: bool>(&self, s1: &[f64], s2: &[f64], out: &mut [Mapped]) {
        for (b, o) in out.iter_mut().enumerate() {
            for i in 0..4 {
                let m = o.motors[i];
                let n = u32::from(m.q1 != s1[4 * b + i]) + u32::from(m.q2 != s2[4 * b + i]);
                o.clipped += n;
                if !TENDON && n != 0 {
                    let j = self.legs[i].geometry.motors_to_joints(m).joints;
                    o.targets[2 * i] = j.hip;
                    o.targets[2 * i + 1] = j.knee;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::STEP_BATCH;
    use crate::spec::{CurveTiming, CurvesSpec, EnvSpec, RobotSpec, TiltPivot};
    use proptest::prelude::*;

    /// The mappers under test: both twins, both timings, both tilt pivots, and the paper text's
    /// curve (which the rigid twin's motors clip).
    fn mappers() -> &'static [ActionMapper] {
        static MAPPERS: std::sync::OnceLock<Vec<ActionMapper>> = std::sync::OnceLock::new();
        MAPPERS.get_or_init(build_mappers)
    }

    fn build_mappers() -> Vec<ActionMapper> {
        let mut out = Vec::new();
        for (robot, env) in [
            (RobotSpec::shipped(), EnvSpec::shipped()),
            (RobotSpec::faithful(), EnvSpec::faithful()),
        ] {
            for timing in [CurveTiming::Polar, CurveTiming::Parametric] {
                for pivot in [TiltPivot::Centre, TiltPivot::Hip] {
                    let mut e = env.clone();
                    e.curves.timing = timing;
                    e.curves.tilt_about = pivot;
                    out.push(ActionMapper::new(&robot, &e).unwrap());
                }
            }
            let mut e = env.clone();
            e.curves = CurvesSpec::paper_text();
            out.push(ActionMapper::new(&robot, &e).unwrap());
        }
        out
    }

    fn bits(m: &Mapped) -> Vec<u64> {
        let mut v: Vec<u64> = m.targets.iter().map(|x| x.to_bits()).collect();
        v.extend(
            m.motors
                .iter()
                .flat_map(|s| [s.q1.to_bits(), s.q2.to_bits()]),
        );
        v.extend(m.feet.iter().flat_map(|p| [p.x.to_bits(), p.z.to_bits()]));
        v.push(u64::from(m.clipped));
        v
    }

    /// Every kernel this CPU runs, one step and in batches (step `k` at every position of a
    /// batch), and the reference kernel, on one mapper.
    fn all_kernels(m: &ActionMapper, k: u64, a: [f64; 4]) -> Vec<Result<Vec<u64>, String>> {
        let mut v = vec![m.map_reference(k, a).map(|o| bits(&o))];
        for kernel in [SimdKernel::Baseline, SimdKernel::Avx] {
            if let Ok(mk) = m.clone().with_kernel(kernel) {
                v.push(mk.map(k, a).map(|o| bits(&o)));
                let mut o = Mapped::default();
                v.push(mk.map_into(k, a, &mut o).map(|()| bits(&o)));
                for b in 0..STEP_BATCH.min(k as usize + 1) {
                    // Steps of the batch before `k` that fail stop it early: not this check's.
                    let k0 = k - b as u64;
                    if (k0..k).any(|j| m.map_reference(j, a).is_err()) {
                        continue;
                    }
                    let mut o = [Mapped::default(); STEP_BATCH];
                    let r = mk.map_steps(k0, a, &mut o);
                    // A later step's error leaves step `k` written.
                    let later =
                        (k + 1..k0 + STEP_BATCH as u64).any(|j| m.map_reference(j, a).is_err());
                    v.push(match r {
                        Err(e) if !later || m.map_reference(k, a).is_err() => Err(e),
                        _ => Ok(bits(&o[b])),
                    });
                }
            }
        }
        v.into_iter()
            .map(|r| r.map_err(|e| e.to_string()))
            .collect()
    }

    #[test]
    fn the_avx_kernel_is_chosen_where_the_cpu_has_it() {
        let m = &mappers()[0];
        assert_eq!(m.kernel(), SimdKernel::detect());
        assert!(m.clone().with_kernel(SimdKernel::Baseline).is_ok());
        let avx = m.clone().with_kernel(SimdKernel::Avx);
        assert_eq!(avx.is_ok(), SimdKernel::Avx.available());
        if let Err(e) = avx {
            assert!(e.to_string().contains("avx"), "{e}");
        }
    }

    #[test]
    fn every_step_of_every_cycle_is_the_reference_bit_for_bit() {
        for m in mappers() {
            let n = u64::from(m.cluster().steps_per_cycle());
            for k in 0..n {
                let a = [
                    (k as f64 / n as f64),
                    1.0,
                    0.5 + 0.5 * ((k * 7) % n) as f64 / n as f64,
                    0.0,
                ];
                let r = all_kernels(m, k, a);
                assert!(r[0].is_ok());
                assert!(r.iter().all(|x| *x == r[0]), "k = {k}: {r:?}");
                // Whole batches that wrap around the cycle's end.
                let mut o = [Mapped::default(); STEP_BATCH];
                m.map_steps(n * 3 + k, a, &mut o).unwrap();
                for (b, ob) in o.iter().enumerate() {
                    assert_eq!(bits(ob), bits(&m.map_reference(k + b as u64, a).unwrap()));
                }
            }
        }
        // The paper text's curve clips on the rigid twin: that path is covered too.
        let m = &mappers()[4];
        let n = u64::from(m.cluster().steps_per_cycle());
        assert!((0..n).any(|k| m.map(k, [1.0; 4]).unwrap().clipped > 0));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]

        /// Random mappers, gait steps and ratios (also outside `[0, 1]`, where targets become
        /// unreachable): every kernel gives the reference's bits, or its error.
        #[test]
        fn kernels_equal_the_reference_bit_for_bit(
            which in 0usize..10,
            k in 0u64..1_000_000,
            a in proptest::array::uniform4(-0.5f64..1.5),
            inside in proptest::bool::ANY,
        ) {
            let m = &mappers()[which];
            let a = if inside { a.map(|x| x.clamp(0.0, 1.0)) } else { a };
            let r = all_kernels(m, k, a);
            prop_assert!(r.iter().all(|x| *x == r[0]), "{:?}", r);
            // A batch with an unreachable step: the steps before it are written, and the error
            // is that step's.
            let mut o = [Mapped::default(); STEP_BATCH];
            let got = m.map_steps(k, a, &mut o).map_err(|e| e.to_string());
            let want: Vec<_> = (0..STEP_BATCH as u64).map(|b| m.map_reference(k + b, a)).collect();
            match want.iter().position(|w| w.is_err()) {
                None => prop_assert!(got.is_ok()),
                Some(first) => {
                    prop_assert_eq!(got, want[first].map(|_| ()).map_err(|e| e.to_string()));
                    for b in 0..first {
                        prop_assert_eq!(bits(&o[b]), bits(want[b].as_ref().unwrap()));
                    }
                }
            }
        }
    }
}
