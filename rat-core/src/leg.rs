//! Leg identities: the order LF, RF, LH, RH used by every array in the crate.

use serde::{Deserialize, Serialize};
use std::fmt;

/// One of the four legs, in the crate-wide order LF, RF, LH, RH.
///
/// Every per-leg array (`[T; 4]`) in this crate is indexed by [`Leg::index`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Leg {
    /// Left front.
    LF,
    /// Right front.
    RF,
    /// Left hind.
    LH,
    /// Right hind.
    RH,
}

/// Front or hind: the two leg designs of the rat robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LegKind {
    /// Fore leg (elbow points backwards, knee angle offset `+beta`).
    Front,
    /// Hind leg (knee points forwards, offset `-beta`, motor signals negated).
    Hind,
}

impl Leg {
    /// All legs in the crate-wide order.
    pub const ALL: [Leg; 4] = [Leg::LF, Leg::RF, Leg::LH, Leg::RH];

    /// Position of this leg in per-leg arrays (LF 0, RF 1, LH 2, RH 3).
    pub const fn index(self) -> usize {
        match self {
            Leg::LF => 0,
            Leg::RF => 1,
            Leg::LH => 2,
            Leg::RH => 3,
        }
    }

    /// The leg at position `i` of a per-leg array, if `i < 4`.
    pub const fn from_index(i: usize) -> Option<Leg> {
        match i {
            0 => Some(Leg::LF),
            1 => Some(Leg::RF),
            2 => Some(Leg::LH),
            3 => Some(Leg::RH),
            _ => None,
        }
    }

    /// Front or hind.
    pub const fn kind(self) -> LegKind {
        match self {
            Leg::LF | Leg::RF => LegKind::Front,
            Leg::LH | Leg::RH => LegKind::Hind,
        }
    }

    /// `+1.0` for a left leg (positive body `y`, REP 103), `-1.0` for a right leg.
    pub const fn side_sign(self) -> f64 {
        match self {
            Leg::LF | Leg::LH => 1.0,
            Leg::RF | Leg::RH => -1.0,
        }
    }

    /// Short upper-case name (`"LF"`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            Leg::LF => "LF",
            Leg::RF => "RF",
            Leg::LH => "LH",
            Leg::RH => "RH",
        }
    }
}

impl fmt::Display for Leg {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for LegKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LegKind::Front => "front",
            LegKind::Hind => "hind",
        })
    }
}

/// The two servo-driven joints of a leg in the rigid twin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Hip (thigh) joint, driven by motor 1.
    Hip,
    /// Knee joint, driven through the tendon by motor 2.
    Knee,
}

/// Index of a joint in the crate-wide joint order `[LF hip, LF knee, RF hip, RF knee, LH hip, ...]`.
pub const fn joint_index(leg: Leg, joint: JointKind) -> usize {
    leg.index() * 2
        + match joint {
            JointKind::Hip => 0,
            JointKind::Knee => 1,
        }
}

/// Number of actuated joints (and motor signals): 2 per leg.
pub const NUM_JOINTS: usize = 8;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_round_trips() {
        for leg in Leg::ALL {
            assert_eq!(Leg::from_index(leg.index()), Some(leg));
        }
        assert_eq!(Leg::from_index(4), None);
    }

    #[test]
    fn joint_order_is_leg_major() {
        assert_eq!(joint_index(Leg::LF, JointKind::Hip), 0);
        assert_eq!(joint_index(Leg::RH, JointKind::Knee), 7);
    }
}
