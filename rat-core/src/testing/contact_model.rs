//! The shared contact-model tests of every engine ([`contact_model_tests!`](crate::contact_model_tests)).

/// The spec's contact model on one engine (`[contact.model]`): its own preset is bit-identical
/// to no model (today's behaviour) on flat and planks, and the other presets and explicit
/// parameters compile, run finite and change the contact. Defines `scene(model, terrain)` (a
/// 40-cluster episode of the shipped rigid twin with the start noise on the joints) for the
/// caller's own tests.
///
/// ```ignore
/// rat_core::contact_model_tests!(
///     rat_rapier::RapierBackend,
///     rat_core::spec::Preset::Rapier,
///     rat_policies::OpenLoopTrot::default()
/// );
/// ```
#[macro_export]
macro_rules! contact_model_tests {
    ($backend:ty, $own:expr, $policy:expr) => {
        fn scene(
            model: Option<$crate::spec::ContactModel>,
            terrain: &str,
        ) -> $crate::scene::CompiledScene {
            let mut spec = $crate::spec::EnvSpec::shipped();
            spec.episode.max_rl_steps = 40;
            spec.episode.init_noise.joint_rad = 0.01;
            let robot = $crate::spec::RobotSpec::shipped()
                .with_contact_model(model)
                .unwrap();
            let terrain = $crate::spec::TerrainSpec::named(terrain).unwrap();
            $crate::scene::CompiledScene::new($crate::spec::Scene { robot, terrain }, spec).unwrap()
        }

        fn run(
            model: Option<$crate::spec::ContactModel>,
            terrain: &str,
        ) -> $crate::rollout::RolloutSummary {
            let scene = scene(model, terrain);
            let mut env = $crate::env::Env::new(<$backend>::new(&scene).unwrap(), &scene);
            $crate::rollout::rollout(&mut env, &mut $policy, 7, None).unwrap()
        }

        fn bits(s: &$crate::rollout::RolloutSummary) -> Vec<u64> {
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
                let own = run(Some($crate::spec::ContactModel::Preset($own)), terrain);
                assert!(none.rl_steps > 20, "{terrain}: {}", none.rl_steps);
                assert_eq!(bits(&none), bits(&own), "{terrain}");
            }
        }

        #[test]
        fn other_presets_and_explicit_parameters_change_the_contact() {
            use $crate::spec::{
                ContactModel, ContactParameters, FrictionCombine, FrictionCone, NormalContact,
                Preset,
            };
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
                .filter(|p| *p != $own)
                .map(ContactModel::Preset)
                .chain([explicit]);
            for m in others {
                let s = run(Some(m), "flat");
                assert!(
                    s.distance_m.is_finite()
                        && s.trajectory.iter().flatten().all(|v| v.is_finite()),
                    "{m:?}: {s:?}"
                );
                assert_ne!(bits(&s), base, "{m:?} ran today's contact");
            }
        }
    };
}
