//! The closed-form IK of [`solve4`](super::solve4) over `N` lanes: the four legs of `N / 4`
//! consecutive physics steps at once, so that the long dependency chains of their `atan2`s
//! interleave. Every lane runs exactly the operations of [`solve`](super::solve) (same bits).

use super::IkParams4;
use crate::fastmath::{self, Lanes, fmax, fmin, lanes_n};
use std::f64::consts::PI;

/// [`IkParams4`] tiled over `N` lanes: lane `i` holds leg `i % 4`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct IkParamsN<L: Lanes> {
    max_reach: L,
    min_reach: L,
    slack: L,
    l1sq: L,
    lasq: L,
    sign: L,
    inv_2l1la: L,
    cos_beta: L,
    sin_beta: L,
    ob_c0: L,
    ob_c1: L,
    lr0: L,
    inv_rp: L,
}

impl<L: Lanes> IkParamsN<L> {
    /// The four legs' constants repeated over the lanes.
    pub(crate) fn tile(p: &IkParams4) -> Self {
        let t = |v: &[f64; 4]| -> L { L::from_fn(|i| v[i % 4]) };
        IkParamsN {
            max_reach: t(&p.max_reach),
            min_reach: t(&p.min_reach),
            slack: t(&p.slack),
            l1sq: t(&p.l1sq),
            lasq: t(&p.lasq),
            sign: t(&p.sign),
            inv_2l1la: t(&p.inv_2l1la),
            cos_beta: t(&p.cos_beta),
            sin_beta: t(&p.sin_beta),
            ob_c0: t(&p.ob_c0),
            ob_c1: t(&p.ob_c1),
            lr0: t(&p.lr0),
            inv_rp: t(&p.inv_rp),
        }
    }
}

/// The shared part of the IK over `N` lanes (see [`Reach4`](super::solver::Reach4)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ReachN<L: Lanes> {
    d2: L,
    fa: L,
    kc: L,
    d: L,
}

/// Distance, reach test, triangle area and knee cosine numerator over `N` lanes.
#[inline(always)]
pub(crate) fn reach_n<L: Lanes>(p: &IkParamsN<L>, x: L, z: L) -> ReachN<L> {
    let d2: L = lanes_n(|i| x[i] * x[i] + z[i] * z[i]);
    let d: L = lanes_n(|i| d2[i].sqrt());
    let dc: L = lanes_n(|i| fmin(fmax(d[i], p.min_reach[i]), p.max_reach[i]));
    let fa: L = lanes_n(|i| {
        fmax(
            (p.max_reach[i] - dc[i])
                * (p.max_reach[i] + dc[i])
                * (dc[i] - p.min_reach[i])
                * (dc[i] + p.min_reach[i]),
            0.0,
        )
    });
    let fa: L = lanes_n(|i| fa[i].sqrt());
    let kc: L = lanes_n(|i| p.l1sq[i] + p.lasq[i] - d2[i]);
    ReachN { d2, d, fa, kc }
}

/// Whether every lane's target is finite and reachable (the test of [`solve`](super::solve)).
#[inline(always)]
pub(crate) fn reachable<L: Lanes>(p: &IkParamsN<L>, r: &ReachN<L>) -> bool {
    let d = r.d;
    L::all(|i| {
        (d[i] <= p.max_reach[i] + p.slack[i]) & (d[i] >= p.min_reach[i] - p.slack[i]) & (d[i] > 0.0)
    })
}

/// The thigh swing angle `psi` over `N` lanes (rad).
#[inline(always)]
pub(crate) fn thigh_n<L: Lanes>(p: &IkParamsN<L>, r: &ReachN<L>, x: L, z: L) -> L {
    let hc: L = lanes_n(|i| p.l1sq[i] + r.d2[i] - p.lasq[i]);
    let hs: L = lanes_n(|i| p.sign[i] * r.fa[i]);
    fastmath::atan2_n(
        lanes_n(|i| x[i] * hc[i] + z[i] * hs[i]),
        lanes_n(|i| -z[i] * hc[i] + x[i] * hs[i]),
    )
}

/// The knee joint angle over `N` lanes (rad).
#[inline(always)]
pub(crate) fn knee_n<L: Lanes>(p: &IkParamsN<L>, r: &ReachN<L>) -> L {
    let gamma_a = fastmath::atan2_n(r.fa, r.kc);
    lanes_n(|i| p.sign[i] * (gamma_a[i] - PI))
}

/// Motor 1 over `N` lanes (rad) from the thigh swing angle.
#[inline(always)]
pub(crate) fn motor1_n<L: Lanes>(p: &IkParamsN<L>, psi: L) -> L {
    lanes_n(|i| p.sign[i] * psi[i])
}

/// Motor 2 over `N` lanes (rad), from `cos(gamma_3)` without trigonometry.
#[inline(always)]
pub(crate) fn tendon_n<L: Lanes>(p: &IkParamsN<L>, r: &ReachN<L>) -> L {
    let cos_g3: L = lanes_n(|i| {
        (r.kc[i] * p.inv_2l1la[i]) * p.cos_beta[i]
            - p.sign[i] * (r.fa[i] * p.inv_2l1la[i]) * p.sin_beta[i]
    });
    let ob: L = lanes_n(|i| fmax(p.ob_c0[i] - p.ob_c1[i] * cos_g3[i], 0.0));
    let ob: L = lanes_n(|i| ob[i].sqrt());
    lanes_n(|i| p.sign[i] * (ob[i] - p.lr0[i]) * p.inv_rp[i])
}
