//! The factors an attribution moves from the source configuration to the target one, and the
//! configurations themselves.
//!
//! A configuration ([`Side`]) is an engine and a robot spec; a factor is the engine, or one part of
//! the robot spec (the physics timestep, the contact section, the servo model, the body). The parts
//! are disjoint, so a coalition of factors (those at the target's value, the others at the
//! source's) gives one configuration whatever the order in which they moved.

use rat_core::engine::EngineId;
use rat_core::spec::{ContactModel, Preset, RobotSpec};
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// One difference between two configurations that an attribution can move on its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Factor {
    /// The engine itself: everything of it that no other factor names (solver, collision
    /// detection, its contact law where the robot spec leaves contact to the engine).
    Engine,
    /// The robot spec's `simulation` section: physics timestep and gravity.
    Timestep,
    /// The robot spec's `contact` section: the contact model (`[contact.model]`: normal
    /// stiffness and damping or rigid, combine rule, cone, no-slip), foot radius and the friction
    /// coefficients. A rigid-twin side that leaves the model to its engine gets that engine's
    /// preset ([`Side::resolved`]), so that "contact" moves the engine's own contact law.
    Contact,
    /// The robot spec's `servo` section: the servo model shared by the eight servos.
    Servo,
    /// The rest of the robot spec (trunk, legs, the faithful twin's section): the body, e.g. the
    /// rigid twin's lumped legs against the faithful twin's sprung, tendon-driven ones.
    Body,
}

impl Factor {
    /// Every factor, in report order.
    pub const ALL: [Factor; 5] = [
        Factor::Engine,
        Factor::Timestep,
        Factor::Contact,
        Factor::Servo,
        Factor::Body,
    ];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Factor::Engine => "engine",
            Factor::Timestep => "timestep",
            Factor::Contact => "contact",
            Factor::Servo => "servo",
            Factor::Body => "body",
        }
    }

    /// Whether the two configurations differ in this factor.
    pub fn differs(self, from: &Side, to: &Side) -> bool {
        let (a, b) = (&from.robot, &to.robot);
        match self {
            Factor::Engine => from.engine != to.engine,
            Factor::Timestep => a.simulation != b.simulation,
            Factor::Contact => a.contact != b.contact,
            Factor::Servo => a.servo != b.servo,
            Factor::Body => {
                a.name != b.name
                    || a.trunk != b.trunk
                    || a.legs != b.legs
                    || a.faithful != b.faithful
            }
        }
    }

    /// Moves this factor of `cfg` to its value in `to`.
    pub fn apply(self, to: &Side, cfg: &mut Side) {
        let (r, t) = (&mut cfg.robot, &to.robot);
        match self {
            Factor::Engine => cfg.engine = to.engine,
            Factor::Timestep => r.simulation = t.simulation,
            Factor::Contact => r.contact = t.contact,
            Factor::Servo => r.servo = t.servo,
            Factor::Body => {
                r.name.clone_from(&t.name);
                r.trunk.clone_from(&t.trunk);
                r.legs.clone_from(&t.legs);
                r.faithful.clone_from(&t.faithful);
            }
        }
    }
}

impl fmt::Display for Factor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Factor {
    type Err = String;

    /// Parses a factor's [`name`](Factor::name).
    ///
    /// # Errors
    /// A message listing the factors for an unknown name.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Factor::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Factor::ALL.iter().map(|f| f.name()).collect();
                format!("unknown factor `{s}`; the factors are {}", names.join(", "))
            })
    }
}

/// One end of an attribution: an engine and the robot spec it simulates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Side {
    /// The engine.
    pub engine: EngineId,
    /// The robot.
    pub robot: RobotSpec,
}

/// The preset that is a built-in engine's own default contact.
pub fn own_preset(engine: EngineId) -> Option<Preset> {
    match engine {
        EngineId::Mujoco => Some(Preset::Mujoco),
        EngineId::Rapier => Some(Preset::Rapier),
        EngineId::Pybullet => Some(Preset::Bullet),
        EngineId::Custom(_) => None,
    }
}

impl Side {
    /// This side with the contact model made explicit where the spec leaves it to the engine: a
    /// rigid-twin robot without `[contact.model]` on a built-in engine gets that engine's own
    /// preset, which the engine compiles bit for bit as no model. The faithful twin (whose
    /// contact softness is its own, the same on every engine) and custom engines are unchanged.
    pub fn resolved(&self) -> Side {
        let mut s = self.clone();
        if s.robot.contact.model.is_none() && s.robot.faithful.is_none() {
            s.robot.contact.model = own_preset(s.engine).map(ContactModel::Preset);
        }
        s
    }

    /// `from` with the factors of `coalition` (a bit mask over `factors`) at their values in `to`.
    pub fn coalition(from: &Side, to: &Side, factors: &[Factor], coalition: usize) -> Side {
        let mut cfg = from.clone();
        for (i, f) in factors.iter().enumerate() {
            if coalition & (1 << i) != 0 {
                f.apply(to, &mut cfg);
            }
        }
        cfg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sides() -> (Side, Side) {
        let a = Side {
            engine: EngineId::Mujoco,
            robot: RobotSpec::shipped(),
        };
        let mut b = Side {
            engine: EngineId::Rapier,
            robot: RobotSpec::shipped(),
        };
        b.robot.simulation.timestep_s = 0.001;
        b.robot.contact.foot_friction.sliding = 0.9;
        (a, b)
    }

    #[test]
    fn the_rigid_twin_gets_its_engines_own_contact_and_the_faithful_twin_keeps_its_own() {
        let a = Side {
            engine: EngineId::Pybullet,
            robot: RobotSpec::shipped(),
        };
        assert_eq!(
            a.resolved().robot.contact.model,
            Some(ContactModel::Preset(Preset::Bullet))
        );
        let b = Side {
            engine: EngineId::Rapier,
            robot: RobotSpec::shipped(),
        };
        assert!(Factor::Contact.differs(&a.resolved(), &b.resolved()));
        assert!(!Factor::Contact.differs(&a, &b));
        let f = Side {
            engine: EngineId::Mujoco,
            robot: RobotSpec::load(std::path::Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../models/robot/rat-faithful.toml"
            )))
            .unwrap(),
        };
        assert_eq!(f.resolved(), f);
        let custom = Side {
            engine: EngineId::Custom("ice"),
            ..a
        };
        assert_eq!(custom.resolved(), custom);
    }

    #[test]
    fn differences_are_found_per_part() {
        let (a, b) = sides();
        let diff: Vec<_> = Factor::ALL
            .into_iter()
            .filter(|f| f.differs(&a, &b))
            .collect();
        assert_eq!(
            diff,
            vec![Factor::Engine, Factor::Timestep, Factor::Contact]
        );
    }

    #[test]
    fn all_factors_moved_give_the_target_and_none_the_source() {
        let (a, b) = sides();
        let all = Factor::ALL;
        assert_eq!(Side::coalition(&a, &b, &all, 0), a);
        assert_eq!(Side::coalition(&a, &b, &all, (1 << all.len()) - 1), b);
        let t = Side::coalition(&a, &b, &all, 1 << 1);
        assert_eq!(t.engine, EngineId::Mujoco);
        assert_eq!(t.robot.simulation.timestep_s, 0.001);
        assert_eq!(t.robot.contact, a.robot.contact);
    }

    #[test]
    fn names_round_trip() {
        for f in Factor::ALL {
            assert_eq!(f.name().parse::<Factor>(), Ok(f));
        }
        assert!(
            "solver"
                .parse::<Factor>()
                .unwrap_err()
                .contains("engine, timestep")
        );
    }
}
