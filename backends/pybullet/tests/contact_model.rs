//! The spec's contact model on this engine: its own preset is bit-identical to no model (today's
//! behaviour), the other presets and explicit parameters compile, run and change the contact
//! (the shared `contact_model_tests!` of rat-core's testing kit).

rat_core::contact_model_tests!(
    rat_pybullet::PyBulletBackend,
    rat_core::spec::Preset::Bullet,
    rat_policies::OpenLoopTrot::default()
);
