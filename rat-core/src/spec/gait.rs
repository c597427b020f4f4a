use crate::error::{SpecError, TimingError};
use serde::{Deserialize, Serialize};

/// How the gait cycle's length in physics steps is derived from the gait frequency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case", deny_unknown_fields)]
pub enum CycleTiming {
    /// The authors' code: `steps_per_cycle = int(1 / (T0 f) / 2)` rounded up to a multiple of
    /// `N_div`, i.e. eq. 9 halved. `f = 0.67 Hz` at `T0 = 0.002 s` gives 376 steps per cycle
    /// (0.752 s) and `n_step = 47` with `N_div = 8`: the default.
    AuthorsCode {
        /// Nominal frequency `f` (Hz).
        frequency_hz: f64,
    },
    /// Eq. 9 as printed: `n_step = 1 / (f T0 N_div)`, which must be a positive whole number
    /// (within 1e-6), or building the time cluster fails with [`TimingError::NotWhole`].
    Eq9 {
        /// Gait frequency `f` (Hz): cycles per second.
        frequency_hz: f64,
    },
}

/// A gait: timing and per-leg phase offsets `phi_i` (in cycles, leg order LF, RF, LH, RH) of
/// eq. 5, `theta_i(t) = 2 pi (t / T + phi_i)`.
///
/// The paper's text gives `phi = (0, 0.5, 0, 0.5)` for the trot. With the leg order LF, RF, LH, RH
/// that moves both left legs together: a *pace*. The authors' code uses diagonal pairs (LF with RH,
/// offsets `(0, pi, pi, 0)`), the real trot, which is the default here. The literal vector is kept
/// as the preset `paper_literal`.
///
/// ```
/// use rat_core::spec::GaitSpec;
/// let trot = GaitSpec::trot();
/// assert_eq!(trot.phase_offsets, [0.0, 0.5, 0.5, 0.0]);
/// assert_eq!(GaitSpec::paper_literal().phase_offsets, GaitSpec::pace().phase_offsets);
/// let cluster = trot.time_cluster(0.002).unwrap();
/// assert_eq!(cluster.n_step(), 47);
/// assert!((cluster.cycle_seconds() - 0.752).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitSpec {
    /// Preset or user name.
    pub name: String,
    /// Cycle-length rule.
    pub timing: CycleTiming,
    /// Number of period divisions `N_div` (time clusters per cycle).
    pub n_div: u32,
    /// Phase offsets `phi_i` in cycles (`[0, 1)`), order LF, RF, LH, RH.
    pub phase_offsets: [f64; 4],
}

impl GaitSpec {
    /// Names of the presets.
    pub const PRESETS: [&'static str; 5] = ["trot", "pace", "bound", "walk", "paper_literal"];

    fn preset(name: &str, phase_offsets: [f64; 4]) -> GaitSpec {
        GaitSpec {
            name: name.to_string(),
            timing: CycleTiming::AuthorsCode { frequency_hz: 0.67 },
            n_div: 8,
            phase_offsets,
        }
    }

    /// Diagonal trot (LF with RH, RF with LH), the authors' gait and the default.
    pub fn trot() -> GaitSpec {
        Self::preset("trot", [0.0, 0.5, 0.5, 0.0])
    }

    /// Pace: both left legs, then both right legs.
    pub fn pace() -> GaitSpec {
        Self::preset("pace", [0.0, 0.5, 0.0, 0.5])
    }

    /// Bound: both front legs, then both hind legs.
    pub fn bound() -> GaitSpec {
        Self::preset("bound", [0.0, 0.0, 0.5, 0.5])
    }

    /// Lateral-sequence walk: LH, LF, RH, RF a quarter cycle apart.
    pub fn walk() -> GaitSpec {
        Self::preset("walk", [0.25, 0.75, 0.0, 0.5])
    }

    /// The paper's printed trot vector `(0, 0.5, 0, 0.5)`, literally (a pace with this leg order).
    pub fn paper_literal() -> GaitSpec {
        Self::preset("paper_literal", [0.0, 0.5, 0.0, 0.5])
    }

    /// A preset by name.
    ///
    /// # Errors
    /// [`SpecError::UnknownGait`] listing [`PRESETS`](Self::PRESETS).
    pub fn named(name: &str) -> Result<GaitSpec, SpecError> {
        match name {
            "trot" => Ok(Self::trot()),
            "pace" => Ok(Self::pace()),
            "bound" => Ok(Self::bound()),
            "walk" => Ok(Self::walk()),
            "paper_literal" => Ok(Self::paper_literal()),
            _ => Err(SpecError::UnknownGait {
                name: name.to_string(),
                known: Self::PRESETS.iter().map(|s| s.to_string()).collect(),
            }),
        }
    }

    /// The time cluster this gait gives at physics timestep `timestep_s` (eq. 9).
    ///
    /// # Errors
    /// [`TimingError`] when the frequency, `N_div` or timestep is not positive, or eq. 9 gives no
    /// whole number of steps.
    pub fn time_cluster(
        &self,
        timestep_s: f64,
    ) -> Result<crate::cluster::TimeCluster, TimingError> {
        crate::cluster::TimeCluster::from_gait(self.timing, self.n_div, timestep_s)
    }

    /// Checks offsets and timing.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] for offsets outside `[0, 1)` or a non-positive `n_div` or frequency.
    pub(crate) fn validate(&self) -> Result<(), SpecError> {
        for (i, p) in self.phase_offsets.iter().enumerate() {
            if !(p.is_finite() && (0.0..1.0).contains(p)) {
                return Err(SpecError::invalid(
                    "gait",
                    format!("gait.phase_offsets[{i}]"),
                    p,
                    "phase offsets are fractions of a cycle in [0, 1)",
                ));
            }
        }
        if self.n_div == 0 {
            return Err(SpecError::invalid(
                "gait",
                "gait.n_div",
                0,
                "must be at least 1",
            ));
        }
        let f = match self.timing {
            CycleTiming::AuthorsCode { frequency_hz } | CycleTiming::Eq9 { frequency_hz } => {
                frequency_hz
            }
        };
        super::check_positive("gait", "gait.timing.frequency_hz", f)
    }
}
