//! The engine-neutral contact model of the robot spec (`[contact.model]`): a named preset per
//! engine (that engine's default contact written as physical parameters) or explicit physical
//! parameters, compiled by every engine into its own knobs (each backend documents its mapping).
//!
//! The canonical form of the normal contact is a spring-damper per unit effective mass: a
//! natural frequency `f` (Hz) and a damping ratio `zeta`, so that a contact carrying a mass `m`
//! of stiffness `k = m (2 pi f)^2` sinks `g / (2 pi f)^2` at rest and an impact at speed `v`
//! rebounds at `e v` with the restitution of a spring-damper that pushes only
//! ([`NormalContact::restitution`]; `0` for `zeta >= 1`). A rigid contact (no penetration at rest,
//! the penetration removed at a rate per step) is the other form.
//!
//! ```
//! use rat_core::spec::{ContactModel, Preset, RobotSpec};
//! let text = rat_core::spec::RobotSpec::shipped()
//!     .to_toml()
//!     .replace("[contact]", "[contact.model]\npreset = \"bullet\"\n\n[contact]");
//! let robot = RobotSpec::from_toml_str(&text, "example").unwrap();
//! assert_eq!(robot.contact.model, Some(ContactModel::Preset(Preset::Bullet)));
//! ```

use super::robot::FrictionCombine;
use crate::error::SpecError;
use serde::{Deserialize, Serialize};

const WHAT: &str = "robot";

/// An engine whose default contact behaviour is a named preset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// MuJoCo 3.17's defaults: `solref = (0.02, 1)`, `solimp = (0.9, 0.95, 0.001, 0.5, 2)`, the
    /// elliptic cone and 5 no-slip iterations this library's MuJoCo backend has always set.
    Mujoco,
    /// The Rapier backend's defaults (`RapierSettings`): contact natural frequency 60 Hz, damping
    /// ratio 10.
    Rapier,
    /// Bullet's defaults: a rigid contact whose penetration is removed at Bullet's error
    /// reduction 0.2 per step, two friction directions (a pyramid).
    Bullet,
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 3] = [Preset::Mujoco, Preset::Rapier, Preset::Bullet];

    /// The lowercase name used in TOML (`mujoco`, `rapier`, `bullet`).
    pub fn name(self) -> &'static str {
        match self {
            Preset::Mujoco => "mujoco",
            Preset::Rapier => "rapier",
            Preset::Bullet => "bullet",
        }
    }

    /// This engine's default contact as physical parameters.
    ///
    /// MuJoCo's soft contact accelerates a penetration `r` by `(1 - d) a0 + d a_ref` with
    /// `a_ref = -b r' - k d r`, `k = 1 / (d_max^2 tc^2 zeta^2)`, `b = 2 / (d_max tc)`: at rest
    /// (`a0 = -g`, `d = d_max`) it sinks `(1 - d) g tc^2 zeta^2`, the static spring of frequency
    /// `1 / (tc zeta sqrt(1 - d))` (35.6 Hz for the defaults), and it moves with the damping ratio
    /// `zeta` (1: no rebound). Rapier's contact is an implicit spring-damper per effective mass of
    /// its natural frequency and damping ratio. Bullet's is rigid (constraint force mixing 0).
    pub fn parameters(self) -> ContactParameters {
        match self {
            Preset::Mujoco => {
                let (tc, zeta, d) = MUJOCO_DEFAULT_SOLREF_SOLIMP;
                ContactParameters {
                    normal: NormalContact::Compliant {
                        natural_frequency_hz: 1.0
                            / (tc * zeta * (1.0 - d).sqrt())
                            / (2.0 * std::f64::consts::PI),
                        damping_ratio: zeta,
                    },
                    combine: FrictionCombine::Max,
                    cone: FrictionCone::Elliptic,
                    noslip_iterations: 5,
                }
            }
            Preset::Rapier => ContactParameters {
                normal: NormalContact::Compliant {
                    natural_frequency_hz: 60.0,
                    damping_ratio: 10.0,
                },
                combine: FrictionCombine::Max,
                cone: FrictionCone::Pyramidal,
                noslip_iterations: 0,
            },
            Preset::Bullet => ContactParameters {
                normal: NormalContact::Rigid {
                    error_reduction: BULLET_DEFAULT_ERP,
                },
                combine: FrictionCombine::Max,
                cone: FrictionCone::Pyramidal,
                noslip_iterations: 0,
            },
        }
    }
}

/// MuJoCo's default `solref` time constant (s), damping ratio and `solimp` `d_max`.
pub const MUJOCO_DEFAULT_SOLREF_SOLIMP: (f64, f64, f64) = (0.02, 1.0, 0.95);

/// Bullet's default contact error reduction per step (`contactERP`).
pub const BULLET_DEFAULT_ERP: f64 = 0.2;

/// The friction cone, where an engine offers a choice (MuJoCo; Rapier's multibodies and Bullet
/// have one kind each and ignore it, see each backend).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionCone {
    /// Linearised: friction bounded per tangent direction.
    Pyramidal,
    /// The Coulomb cone: the tangent force's norm bounded.
    Elliptic,
}

/// The normal (penetration) part of the contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum NormalContact {
    /// A spring-damper per unit effective mass.
    Compliant {
        /// Natural frequency (Hz), in `[1, 1000]`: the static sink is `g / (2 pi f)^2`.
        natural_frequency_hz: f64,
        /// Damping ratio, in `[0, 20]`.
        damping_ratio: f64,
    },
    /// No penetration at rest; a penetration is removed at `error_reduction` per step.
    Rigid {
        /// Share of the penetration removed per step, in `(0, 1]`.
        error_reduction: f64,
    },
}

impl NormalContact {
    /// The static sink (m) under gravity `g` (m/s^2): `g / (2 pi f)^2`, `0` for a rigid contact.
    pub fn static_penetration_m(&self, g: f64) -> f64 {
        match *self {
            NormalContact::Compliant {
                natural_frequency_hz,
                ..
            } => g / (2.0 * std::f64::consts::PI * natural_frequency_hz).powi(2),
            NormalContact::Rigid { .. } => 0.0,
        }
    }

    /// The coefficient of restitution of a linear spring-damper with this damping ratio whose
    /// force only pushes (the contact ends when the force reaches zero, before the spring is
    /// relaxed; Schwager and Poeschel 2007, no gravity during the impact):
    /// `exp(-zeta / s (pi - atan2(2 zeta s, 1 - 2 zeta^2)))`, `s = sqrt(1 - zeta^2)`, below
    /// critical damping; `0` at and above it and for a rigid contact.
    pub fn restitution(&self) -> f64 {
        match *self {
            NormalContact::Compliant { damping_ratio, .. } if damping_ratio < 1.0 => {
                let z = damping_ratio;
                let s = (1.0 - z * z).sqrt();
                (-z / s * (std::f64::consts::PI - (2.0 * z * s).atan2(1.0 - 2.0 * z * z))).exp()
            }
            _ => 0.0,
        }
    }
}

/// Explicit physical contact parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParameters {
    /// Normal contact.
    pub normal: NormalContact,
    /// How a pair's friction follows from its two geoms'.
    pub combine: FrictionCombine,
    /// Friction cone.
    pub cone: FrictionCone,
    /// MuJoCo's no-slip iterations, in `[0, 100]` (0: none; engines without them ignore it).
    #[serde(default)]
    pub noslip_iterations: u32,
}

/// The contact model of a robot spec: an engine's defaults or explicit parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ContactModel {
    /// An engine's defaults: on that engine exactly its default contact, on another engine the
    /// preset's [`parameters`](Preset::parameters) through that engine's mapping.
    Preset(Preset),
    /// Explicit parameters.
    Explicit(ContactParameters),
}

/// The TOML form of a preset: `preset = "mujoco"`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PresetTable {
    preset: Preset,
}

impl ContactModel {
    /// The physical parameters: a preset's or the explicit ones.
    pub fn parameters(&self) -> ContactParameters {
        match *self {
            ContactModel::Preset(p) => p.parameters(),
            ContactModel::Explicit(p) => p,
        }
    }

    /// Checks every parameter's range.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] naming `contact.model.<field>`, its value and its range.
    pub fn validate(&self) -> Result<(), SpecError> {
        let ContactModel::Explicit(p) = self else {
            return Ok(());
        };
        let check = |field: &str, v: f64, lo: f64, hi: f64, open_low: bool| {
            let ok = v.is_finite() && v <= hi && if open_low { v > lo } else { v >= lo };
            if ok {
                Ok(())
            } else {
                let l = if open_low { "(" } else { "[" };
                Err(SpecError::invalid(
                    WHAT,
                    format!("contact.model.{field}"),
                    v,
                    format!("must lie in {l}{lo}, {hi}]"),
                ))
            }
        };
        match p.normal {
            NormalContact::Compliant {
                natural_frequency_hz,
                damping_ratio,
            } => {
                check(
                    "normal.natural_frequency_hz",
                    natural_frequency_hz,
                    1.0,
                    1000.0,
                    false,
                )?;
                check("normal.damping_ratio", damping_ratio, 0.0, 20.0, false)?;
            }
            NormalContact::Rigid { error_reduction } => {
                check("normal.error_reduction", error_reduction, 0.0, 1.0, true)?;
            }
        }
        if p.noslip_iterations > 100 {
            return Err(SpecError::invalid(
                WHAT,
                "contact.model.noslip_iterations",
                p.noslip_iterations,
                "must lie in [0, 100]",
            ));
        }
        Ok(())
    }
}

/// Serde glue: `ContactModel::Preset` reads and writes as `{ preset = "..." }`.
pub(crate) mod serde_model {
    use super::{ContactModel, ContactParameters, PresetTable};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Raw {
        Preset(PresetTable),
        Explicit(ContactParameters),
    }

    pub(crate) fn serialize<S: Serializer>(
        m: &Option<ContactModel>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        m.map(|m| match m {
            ContactModel::Preset(preset) => Raw::Preset(PresetTable { preset }),
            ContactModel::Explicit(p) => Raw::Explicit(p),
        })
        .serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<ContactModel>, D::Error> {
        let raw = Option::<toml::Value>::deserialize(d)?;
        let Some(v) = raw else { return Ok(None) };
        let has_preset = v.get("preset").is_some();
        if has_preset {
            let t = PresetTable::deserialize(v).map_err(|e| {
                serde::de::Error::custom(format!(
                    "contact.model: a preset table holds only `preset` (mujoco, rapier or bullet): {e}"
                ))
            })?;
            Ok(Some(ContactModel::Preset(t.preset)))
        } else {
            let p = ContactParameters::deserialize(v).map_err(|e| {
                serde::de::Error::custom(format!(
                    "contact.model: give `preset`, or `normal`, `combine` and `cone`: {e}"
                ))
            })?;
            Ok(Some(ContactModel::Explicit(p)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mujoco_preset_is_its_static_spring() {
        let p = Preset::Mujoco.parameters();
        let NormalContact::Compliant {
            natural_frequency_hz,
            damping_ratio,
        } = p.normal
        else {
            panic!("{p:?}")
        };
        // (1 - d) g tc^2 zeta^2 = 0.05 x 9.81 x 4e-4 m.
        let sink = p.normal.static_penetration_m(9.81);
        assert!((sink - 0.05 * 9.81 * 4e-4).abs() < 1e-12, "{sink}");
        assert!((natural_frequency_hz - 35.588).abs() < 1e-3);
        assert_eq!(damping_ratio, 1.0);
        assert_eq!(p.normal.restitution(), 0.0);
        assert_eq!(
            Preset::Bullet
                .parameters()
                .normal
                .static_penetration_m(9.81),
            0.0
        );
    }

    #[test]
    fn restitution_follows_the_damping_ratio() {
        let n = NormalContact::Compliant {
            natural_frequency_hz: 50.0,
            damping_ratio: 0.2,
        };
        let e = n.restitution();
        assert!((e - 0.5717).abs() < 1e-4, "{e}");
    }

    #[test]
    fn out_of_range_parameters_are_named() {
        let mut p = Preset::Rapier.parameters();
        p.normal = NormalContact::Compliant {
            natural_frequency_hz: 0.5,
            damping_ratio: 1.0,
        };
        match ContactModel::Explicit(p).validate().unwrap_err() {
            SpecError::Invalid { field, .. } => {
                assert_eq!(field, "contact.model.normal.natural_frequency_hz")
            }
            e => panic!("{e}"),
        }
        p.normal = NormalContact::Rigid {
            error_reduction: 0.0,
        };
        assert!(ContactModel::Explicit(p).validate().is_err());
        p.normal = NormalContact::Rigid {
            error_reduction: 0.2,
        };
        p.noslip_iterations = 101;
        match ContactModel::Explicit(p).validate().unwrap_err() {
            SpecError::Invalid { field, value, .. } => {
                assert_eq!(field, "contact.model.noslip_iterations");
                assert_eq!(value, "101");
            }
            e => panic!("{e}"),
        }
    }

    fn with_model(table: &str) -> String {
        crate::spec::robot::SHIPPED_ROBOT.replace("[contact]\n", &format!("[contact]\n{table}\n"))
    }

    #[test]
    fn explicit_and_preset_models_load_and_round_trip() {
        use crate::spec::RobotSpec;
        let text = with_model(
            "model = { normal = { kind = \"compliant\", natural_frequency_hz = 40.0, damping_ratio = 0.5 }, combine = \"average\", cone = \"pyramidal\" }",
        );
        let r = RobotSpec::from_toml_str(&text, "explicit.toml").unwrap();
        let Some(ContactModel::Explicit(p)) = r.contact.model else {
            panic!("{:?}", r.contact.model)
        };
        assert_eq!(p.combine, FrictionCombine::Average);
        assert_eq!(p.noslip_iterations, 0);
        assert_eq!(r.friction_combine(), FrictionCombine::Average);
        let back = RobotSpec::from_toml_str(&r.to_toml(), "roundtrip").unwrap();
        assert_eq!(back, r);
        let text = with_model("model = { preset = \"mujoco\" }");
        let r = RobotSpec::from_toml_str(&text, "preset.toml").unwrap();
        assert_eq!(r.contact.model, Some(ContactModel::Preset(Preset::Mujoco)));
        assert_eq!(RobotSpec::from_toml_str(&r.to_toml(), "rt").unwrap(), r);
        // Absent: the shipped file, unchanged.
        assert_eq!(RobotSpec::shipped().contact.model, None);
        let over = RobotSpec::shipped()
            .with_contact_model(Some(ContactModel::Preset(Preset::Bullet)))
            .unwrap();
        assert_eq!(over.friction_combine(), FrictionCombine::Max);
    }

    #[test]
    fn bad_model_tables_are_typed_errors_naming_the_field() {
        use crate::spec::RobotSpec;
        for table in [
            "model = { preset = \"ode\" }",
            "model = { preset = \"mujoco\", cone = \"elliptic\" }",
            "model = { normal = { kind = \"rigid\", error_reduction = 0.2 }, combine = \"max\" }",
        ] {
            let e = RobotSpec::from_toml_str(&with_model(table), "bad.toml").unwrap_err();
            assert!(matches!(e, SpecError::Parse { .. }), "{table}: {e}");
            assert!(e.to_string().contains("contact.model"), "{e}");
        }
        let text = with_model(
            "model = { normal = { kind = \"compliant\", natural_frequency_hz = 40.0, damping_ratio = 25.0 }, combine = \"max\", cone = \"elliptic\" }",
        );
        match RobotSpec::from_toml_str(&text, "range.toml").unwrap_err() {
            SpecError::Invalid { field, value, .. } => {
                assert_eq!(field, "contact.model.normal.damping_ratio");
                assert_eq!(value, "25");
            }
            e => panic!("{e}"),
        }
    }

    #[test]
    fn the_calibration_report_robots_load_with_their_model() {
        use crate::spec::RobotSpec;
        for (name, text) in [
            (
                "rat-contact.toml",
                include_str!("../../../reports/contact-calibration/rat-contact.toml"),
            ),
            (
                "rat-faithful-contact.toml",
                include_str!("../../../reports/contact-calibration/rat-faithful-contact.toml"),
            ),
        ] {
            let r = RobotSpec::from_toml_str(text, name).unwrap();
            let p = r.contact.model.unwrap().parameters();
            assert_eq!(p.noslip_iterations, 5, "{name}");
            assert!(
                (p.normal.static_penetration_m(9.81)
                    - Preset::Mujoco
                        .parameters()
                        .normal
                        .static_penetration_m(9.81))
                .abs()
                    < 1e-8,
                "{name}"
            );
        }
    }
}
