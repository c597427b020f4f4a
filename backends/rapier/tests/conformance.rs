//! The backend conformance kit of rat-core, one test per check.

rat_core::conformance_tests!(rat_rapier::RapierEngine::default());
rat_core::conformance_tests!(rat_rapier::RapierEngine::default(), faithful);
