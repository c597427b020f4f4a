//! rat-core's backend conformance kit on the MuJoCo backend: the rigid twin and the faithful twin.
use rat_mujoco::MujocoEngine;
rat_core::conformance_tests!(rat_mujoco::MujocoEngine);
rat_core::conformance_tests!(MujocoEngine, faithful);

/// The contact scenes after calibration (`examples/contact_calibration.rs`): every one within 3 %
/// of its analytic answer (the sticking box within 1 % of a frictionless slide).
mod contact {
    rat_core::contact_tests!(
        rat_mujoco::MujocoBackend,
        rat_core::testing::ContactTolerances {
            static_load: 0.03,
            bounce: 0.03,
            incline_slide: 0.03,
            incline_stick: 0.01,
            drag: 0.03,
            step_edge: 0.03,
        }
    );
}
