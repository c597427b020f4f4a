//! rat-core's backend conformance kit on the MuJoCo backend.
rat_core::conformance_tests!(|scene| rat_mujoco::MujocoBackend::new(scene));
