//! rat-core's backend conformance kit on the MuJoCo backend: the rigid twin and the faithful twin.
use rat_mujoco::MujocoEngine;
rat_core::conformance_tests!(rat_mujoco::MujocoEngine);
rat_core::conformance_tests!(MujocoEngine, faithful);
