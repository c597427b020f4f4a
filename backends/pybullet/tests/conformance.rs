//! The rat-core conformance kit on the in-process backend (every servo mode's default build).
use rat_core::spec::Scene;
use rat_pybullet::PyBulletBackend;

rat_core::conformance_tests!(|scene: &Scene| PyBulletBackend::new(scene));
