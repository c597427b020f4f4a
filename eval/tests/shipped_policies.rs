//! The trained policies shipped in `models/policies/` (one per terrain trained on MuJoCo with the
//! shipped PPO defaults, reports/paper/README.md; and a flat and a planks policy trained on each of
//! Rapier and PyBullet for the transfer report) load, are the ones `rat-bench transfer` finds,
//! and walk their terrain on MuJoCo as the report says: a deterministic evaluation with the
//! evaluation start noise over seeds 0..EPISODES must reach each policy's floor below.
#![cfg(feature = "mujoco")]

use rat_core::engine::EngineId;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_eval::EvalError;
use rat_eval::evaluate::{EvalConfig, evaluate};
use rat_eval::policy::{PolicySource, discover_policies};
use rat_eval::registry::builtin;
use rat_eval::rollout::rollout_report;
use rat_policies::PpoConfig;
use rat_policies::checkpoint::PolicyFile;
use std::path::{Path, PathBuf};

/// Episodes per policy (reset seeds `0..EPISODES`).
const EPISODES: usize = 10;

/// Per shipped policy: directory under `models/policies/`, terrain, and floors for the
/// deterministic evaluation over seeds `0..EPISODES` on MuJoCo: minimum number of episodes that
/// cross the finish line and minimum mean forward distance (m). The floors sit below what the
/// shipped files give (reports/paper/README.md, "Shipped policies"), so the test fails if a policy
/// file, the env or the MuJoCo scene changes what the policy does.
const EXPECTED: &[(&str, &str, usize, f64)] = &[
    // 10 of 10 passed, 4.16 m (the open-loop trot: 10, 3.30 m).
    ("flat", "flat", 10, 3.9),
    // 1 of 10, 1.03 m (trot: 0, 0.66 m).
    ("logs", "logs", 1, 0.9),
    // 8 of 10, 2.41 m (trot: 5, 1.44 m; over seeds 0..29 both pass about half, README).
    ("planks", "planks", 6, 2.0),
    // 3 of 10, 1.05 m (trot: 6, 2.12 m).
    ("stairs", "stairs", 2, 0.9),
    // 10 of 10, 3.13 m (trot: 8, 2.15 m).
    ("uphill", "uphill", 9, 2.7),
];

fn policies_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/policies")
}

/// The policies shipped for the transfer report's source-engine axis: directory, engine, terrain.
const OTHER_ENGINES: &[(&str, &str, &str)] = &[
    ("pybullet-flat", "pybullet", "flat"),
    ("pybullet-planks", "pybullet", "planks"),
    ("rapier-flat", "rapier", "flat"),
    ("rapier-planks", "rapier", "planks"),
];

#[test]
fn one_shipped_policy_per_terrain_trained_on_mujoco_and_flat_and_planks_on_the_others() {
    let found = discover_policies(&policies_dir()).unwrap();
    let mut terrains: Vec<String> = vec![];
    let mut others: Vec<&str> = vec![];
    for p in &found {
        let f = p.file.as_ref().expect("a trained policy");
        let dir = p.path.as_ref().unwrap().parent().unwrap();
        let name = dir.file_name().unwrap().to_str().unwrap();
        let config = PpoConfig::load(dir.join("config.toml")).unwrap();
        assert_eq!(f.trained.config, config, "{name}");
        assert!(dir.join("curve.svg").is_file(), "{name}");
        if let Some(&(dir_name, engine, terrain)) = OTHER_ENGINES.iter().find(|o| o.0 == name) {
            assert_eq!(f.trained.backend, engine, "{name}");
            assert_eq!(f.trained.terrain, terrain, "{name}");
            others.push(dir_name);
            continue;
        }
        assert_eq!(f.trained.backend, "mujoco", "{}", p.label);
        let (_, terrain, _, _) = EXPECTED
            .iter()
            .find(|e| e.0 == name)
            .unwrap_or_else(|| panic!("{name} is not in EXPECTED"));
        assert_eq!(&f.trained.terrain, terrain, "{name}");
        terrains.push(f.trained.terrain.clone());
    }
    terrains.sort();
    assert_eq!(terrains, ["flat", "logs", "planks", "stairs", "uphill"]);
    assert_eq!(
        others,
        [
            "pybullet-flat",
            "pybullet-planks",
            "rapier-flat",
            "rapier-planks"
        ]
    );
}

#[test]
fn shipped_policies_walk_their_terrain_on_mujoco() {
    for &(name, terrain, min_passed, min_distance_m) in EXPECTED {
        let path = policies_dir().join(name).join("policy.json");
        let policy = PolicySource::load(&path).unwrap();
        let cfg = EvalConfig {
            engine: EngineId::Mujoco,
            scene: Scene::shipped(terrain).unwrap(),
            env: EnvSpec::shipped(),
            episodes: EPISODES,
            first_seed: 0,
            rl_steps: None,
            threads: 2,
        };
        let s = evaluate(&builtin(), &[policy], &cfg).unwrap().remove(0);
        let passed = s.per_episode.iter().filter(|e| e.passed).count();
        assert!(
            passed >= min_passed && s.mean_distance_m >= min_distance_m,
            "{name} on {terrain}: {passed}/{EPISODES} passed (floor {min_passed}), \
             {:.3} m (floor {min_distance_m})",
            s.mean_distance_m
        );
    }
}

/// The flat policies trained on Rapier and PyBullet walk farther on their own engine than the
/// open-loop trot does there (deterministic, seeds 0..5, evaluation start noise): each engine lets
/// a trained gait walk farther than the trot, so the transfer report's "best here" bound is not
/// just the trot's speed. Floors in metres, below the shipped files' figures.
#[test]
#[cfg(all(feature = "rapier", feature = "pybullet"))]
fn flat_policies_of_the_other_engines_outwalk_the_trot_there() {
    // (directory, engine, the trot's distance there at most, the policy's at least): Rapier
    // trot 2.12 m against the policy's 2.59 m, PyBullet 2.64 m against 3.08 m.
    for (name, engine, trot_max_m, policy_min_m) in [
        ("rapier-flat", "rapier", 2.2, 2.45),
        ("pybullet-flat", "pybullet", 2.75, 2.9),
    ] {
        let registry = builtin();
        let cfg = EvalConfig {
            engine: registry.parse(engine).unwrap(),
            scene: Scene::shipped("flat").unwrap(),
            env: EnvSpec::shipped(),
            episodes: 5,
            first_seed: 0,
            rl_steps: None,
            threads: 2,
        };
        let path = policies_dir().join(name).join("policy.json");
        let runs = evaluate(
            &registry,
            &[PolicySource::trot(), PolicySource::load(&path).unwrap()],
            &cfg,
        )
        .unwrap();
        let (trot, learned) = (&runs[0], &runs[1]);
        assert!(
            trot.mean_distance_m <= trot_max_m && learned.mean_distance_m >= policy_min_m,
            "{name} on {engine}: trot {:.3} m (at most {trot_max_m}), policy {:.3} m (at least \
             {policy_min_m})",
            trot.mean_distance_m,
            learned.mean_distance_m
        );
    }
}

/// `rat-bench rollout --backend mujoco --terrain planks --policy models/policies/planks/policy.json`
/// (seed 0, the training start noise of the policy's env spec) crosses the finish line, where the
/// open-loop trot falls at the first planks from the same start (checked here too).
#[test]
fn the_planks_policy_crosses_planks_on_seed_0() -> Result<(), EvalError> {
    let file = PolicyFile::load(policies_dir().join("planks/policy.json")).unwrap();
    let scene = CompiledScene::new(Scene::shipped("planks").unwrap(), file.env_spec.clone())?;
    let compiled = builtin().compile(EngineId::Mujoco, &scene)?;
    let learned = rollout_report(compiled.as_ref(), &mut file.to_policy(), "planks", 0)?;
    assert!(learned.summary.passed, "{:?}", learned.summary.termination);
    let trot = rollout_report(
        compiled.as_ref(),
        &mut rat_policies::OpenLoopTrot::default(),
        "trot",
        0,
    )?;
    assert!(!trot.summary.passed);
    Ok(())
}
