//! rat-core's backend conformance kit on the MuJoCo backend.
rat_core::conformance_tests!(rat_mujoco::MujocoEngine);
