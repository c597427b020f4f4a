//! The spec's contact model on this engine: its own preset is bit-identical to no model (today's
//! behaviour), the other presets and explicit parameters compile, run and change the contact
//! (the shared `contact_model_tests!` of rat-core's testing kit).
use rat_core::spec::{ContactModel, FrictionCombine, Preset};

const OWN: Preset = Preset::Mujoco;

rat_core::contact_model_tests!(
    rat_mujoco::MujocoBackend,
    OWN,
    rat_policies::OpenLoopTrot::default()
);

#[test]
fn own_preset_writes_the_same_mjcf_and_other_rules_plan_the_friction() {
    let text = |m| rat_mujoco::mjcf(&scene(m, "planks")).unwrap();
    assert_eq!(text(None), text(Some(ContactModel::Preset(OWN))));
    let mut p = Preset::Bullet.parameters();
    p.combine = FrictionCombine::Min;
    let xml = text(Some(ContactModel::Explicit(p)));
    assert!(
        xml.contains(r#"cone="pyramidal" noslip_iterations="0""#),
        "{xml}"
    );
    // min(1.4, 1.0) on the feet, the terrain 0 so that MuJoCo's maximum gives it.
    assert!(xml.contains(r#"friction="1 0.005 0.0001""#), "{xml}");
    assert!(!xml.contains(r#"friction="1.4"#), "{xml}");
    assert!(
        xml.contains(r#"type="plane" size="0 0 0.05" friction="0 0 0""#),
        "{xml}"
    );
}
