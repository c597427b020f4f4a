//! The rat-core conformance kit on the in-process backend (every servo mode's default build).
rat_core::conformance_tests!(rat_pybullet::PyBulletEngine::default());
use rat_pybullet::PyBulletEngine;
rat_core::conformance_tests!(PyBulletEngine::default(), faithful);
