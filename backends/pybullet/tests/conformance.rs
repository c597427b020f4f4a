//! The rat-core conformance kit on the in-process backend (every servo mode's default build).
rat_core::conformance_tests!(rat_pybullet::PyBulletEngine::default());
use rat_pybullet::PyBulletEngine;
rat_core::conformance_tests!(PyBulletEngine::default(), faithful);

/// The contact scenes after calibration (`examples/contact_calibration.rs`): within 5 % of their
/// analytic answers (the sticking box within 1 % of a frictionless slide), except the static
/// sink: Bullet's Dantzig solver keeps only the error reduction of a contact's stiffness and
/// damping, so a body rests on Bullet's margin whatever the stiffness (tested below).
mod contact {
    use rat_core::canonical::{
        CanonicalBackend, CanonicalScene, ContactSceneKind, ContactSceneSpec,
    };
    use rat_core::spec::NormalContact;
    use rat_core::testing::{CONTACT_TIMESTEP_S, ContactTolerances, canonical_contact};
    use rat_pybullet::PyBulletBackend;

    const TOL: ContactTolerances = ContactTolerances {
        static_load: 0.05,
        bounce: 0.05,
        incline_slide: 0.05,
        incline_stick: 0.01,
        drag: 0.05,
        step_edge: 0.05,
    };

    #[test]
    fn contact_bounce() {
        canonical_contact::<PyBulletBackend>(ContactSceneKind::Bounce, &TOL).unwrap();
    }
    #[test]
    fn contact_incline_slide() {
        canonical_contact::<PyBulletBackend>(ContactSceneKind::InclineSlide, &TOL).unwrap();
    }
    #[test]
    fn contact_incline_stick() {
        canonical_contact::<PyBulletBackend>(ContactSceneKind::InclineStick, &TOL).unwrap();
    }
    #[test]
    fn contact_drag() {
        canonical_contact::<PyBulletBackend>(ContactSceneKind::Drag, &TOL).unwrap();
    }
    #[test]
    fn contact_step_edge() {
        canonical_contact::<PyBulletBackend>(ContactSceneKind::StepEdge, &TOL).unwrap();
    }

    /// Under the Dantzig solver the sphere rests 0.01 mm deep (Bullet's margin) at 10 Hz as at
    /// 100 Hz, where the spring-damper sinks 2.5 mm and 0.025 mm.
    #[test]
    fn static_sink_is_bullets_margin_whatever_the_stiffness() {
        for hz in [10.0, 100.0] {
            let mut spec = ContactSceneSpec::default_of(ContactSceneKind::StaticLoad);
            spec.normal = NormalContact::Compliant {
                natural_frequency_hz: hz,
                damping_ratio: 1.0,
            };
            let traj = PyBulletBackend::simulate(
                &CanonicalScene::Contact(spec),
                9.81,
                CONTACT_TIMESTEP_S,
                spec.duration_s,
            )
            .unwrap();
            let c = rat_core::canonical::compare_contact(&spec, 9.81, &traj).unwrap();
            assert!((c.measured - 0.01).abs() < 1e-3, "{hz} Hz: {c:?}");
        }
    }
}
