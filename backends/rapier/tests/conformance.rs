//! The backend conformance kit of rat-core, one test per check.

rat_core::conformance_tests!(rat_rapier::RapierEngine::default());
rat_core::conformance_tests!(rat_rapier::RapierEngine::default(), faithful);

/// The contact scenes after calibration (`examples/contact_calibration.rs`): every one within 2 %
/// of its analytic answer (the sticking box within 1 % of a frictionless slide).
mod contact {
    rat_core::contact_tests!(
        rat_rapier::RapierBackend,
        rat_core::testing::ContactTolerances {
            static_load: 0.02,
            bounce: 0.02,
            incline_slide: 0.02,
            incline_stick: 0.01,
            drag: 0.02,
            step_edge: 0.02,
        }
    );
}
