use rat_core::error::PolicyError;
use rat_core::policy::{Policy, check_buffers};
use rat_core::spec::ActionSpace;

/// The open-loop baseline: the same radius ratio on every leg at every step, so the feet follow the
/// predefined curve (scaled by `ratio`) with the gait's phase offsets. `ratio = 1` is the plain trot
/// of the paper's comparisons.
///
/// ```
/// use rat_policies::OpenLoopTrot;
/// use rat_core::policy::Policy;
/// let mut p = OpenLoopTrot::default();
/// let mut a = [0.0; 4];
/// p.act(&[0.0; 12], &mut a).unwrap();
/// assert_eq!(a, [1.0; 4]);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct OpenLoopTrot {
    ratios: [f64; 4],
    name: String,
}

impl Default for OpenLoopTrot {
    fn default() -> Self {
        OpenLoopTrot::new(1.0)
    }
}

impl OpenLoopTrot {
    /// The same `ratio` on every leg (clamped into `[0, 1]`; NaN becomes 1).
    pub fn new(ratio: f64) -> Self {
        let r = if ratio.is_nan() {
            1.0
        } else {
            ratio.clamp(0.0, 1.0)
        };
        OpenLoopTrot {
            ratios: [r; 4],
            name: if r == 1.0 {
                "trot".into()
            } else {
                format!("trot@{r}")
            },
        }
    }

    /// Per-leg ratios (LF, RF, LH, RH), each clamped into `[0, 1]`.
    pub fn per_leg(ratios: [f64; 4]) -> Self {
        let r = ratios.map(|v| if v.is_nan() { 1.0 } else { v.clamp(0.0, 1.0) });
        OpenLoopTrot {
            ratios: r,
            name: format!("open_loop{r:?}"),
        }
    }

    /// The ratios.
    pub fn ratios(&self) -> [f64; 4] {
        self.ratios
    }
}

impl Policy for OpenLoopTrot {
    fn name(&self) -> &str {
        &self.name
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Hierarchical
    }

    fn act(&mut self, observation: &[f64], action: &mut [f64]) -> Result<(), PolicyError> {
        check_buffers(&self.name, ActionSpace::Hierarchical, observation, action)?;
        action.copy_from_slice(&self.ratios);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrong_buffers_are_typed_errors() {
        let mut p = OpenLoopTrot::default();
        let mut a = [0.0; 4];
        assert!(matches!(
            p.act(&[0.0; 11], &mut a),
            Err(PolicyError::ObservationLength {
                expected: 12,
                got: 11,
                ..
            })
        ));
        let mut a = [0.0; 8];
        assert!(matches!(
            p.act(&[0.0; 12], &mut a),
            Err(PolicyError::ActionLength { .. })
        ));
    }

    #[test]
    fn ratios_are_clamped() {
        assert_eq!(OpenLoopTrot::new(3.0).ratios(), [1.0; 4]);
        assert_eq!(
            OpenLoopTrot::per_leg([0.5, -1.0, f64::NAN, 1.0]).ratios(),
            [0.5, 0.0, 1.0, 1.0]
        );
    }
}
