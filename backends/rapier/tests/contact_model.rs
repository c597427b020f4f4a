//! The spec's contact model on this engine: its own preset is bit-identical to no model (today's
//! behaviour), the other presets and explicit parameters compile, run and change the contact.
use rat_core::env::Env;
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::scene::CompiledScene;
use rat_core::spec::{
    ContactModel, ContactParameters, EnvSpec, FrictionCombine, FrictionCone, NormalContact, Preset,
    RobotSpec, Scene, TerrainSpec,
};
use rat_policies::OpenLoopTrot;
use rat_rapier::RapierBackend as Backend;

const OWN: Preset = Preset::Rapier;

fn scene(model: Option<ContactModel>, terrain: &str) -> CompiledScene {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = 40;
    spec.episode.init_noise.joint_rad = 0.01;
    let robot = RobotSpec::shipped().with_contact_model(model).unwrap();
    let terrain = TerrainSpec::named(terrain).unwrap();
    CompiledScene::new(Scene { robot, terrain }, spec).unwrap()
}

fn run(model: Option<ContactModel>, terrain: &str) -> RolloutSummary {
    let scene = scene(model, terrain);
    let mut env = Env::new(Backend::new(&scene).unwrap(), &scene);
    rollout(&mut env, &mut OpenLoopTrot::default(), 7, None).unwrap()
}

fn bits(s: &RolloutSummary) -> Vec<u64> {
    s.trajectory
        .iter()
        .flat_map(|p| p.iter().map(|v| v.to_bits()))
        .chain([
            s.distance_m.to_bits(),
            s.episode_return.to_bits(),
            s.mechanical_energy_j.to_bits(),
        ])
        .collect()
}

#[test]
fn own_preset_is_bit_identical_to_no_model() {
    for terrain in ["flat", "planks"] {
        let none = run(None, terrain);
        let own = run(Some(ContactModel::Preset(OWN)), terrain);
        assert!(none.rl_steps > 20, "{terrain}: {}", none.rl_steps);
        assert_eq!(bits(&none), bits(&own), "{terrain}");
    }
}

#[test]
fn other_presets_and_explicit_parameters_change_the_contact() {
    let base = bits(&run(None, "flat"));
    let explicit = ContactModel::Explicit(ContactParameters {
        normal: NormalContact::Compliant {
            natural_frequency_hz: 20.0,
            damping_ratio: 0.3,
        },
        combine: FrictionCombine::Min,
        cone: FrictionCone::Pyramidal,
        noslip_iterations: 0,
    });
    let others = Preset::ALL
        .into_iter()
        .filter(|p| *p != OWN)
        .map(ContactModel::Preset)
        .chain([explicit]);
    for m in others {
        let s = run(Some(m), "flat");
        assert!(
            s.distance_m.is_finite() && s.trajectory.iter().flatten().all(|v| v.is_finite()),
            "{m:?}: {s:?}"
        );
        assert_ne!(bits(&s), base, "{m:?} ran today's contact");
    }
}
