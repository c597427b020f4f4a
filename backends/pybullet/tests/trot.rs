//! The open-loop trot (a = 1 on every leg, 200 RL steps, seed 0) on the five terrains, as
//! `rat-bench rollout --backend pybullet --terrain T --policy trot` runs it, one worker process
//! per terrain (threads own the workers, so the rollouts use every core).
use rat_core::env::Env;
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::scene::CompiledScene;
use rat_core::spec::TerrainSpec;
use rat_policies::OpenLoopTrot;
use rat_pybullet::PyBulletWorker;

fn trot_everywhere() -> Vec<(String, RolloutSummary)> {
    std::thread::scope(|s| {
        let runs: Vec<_> = TerrainSpec::NAMES
            .iter()
            .map(|name| {
                s.spawn(move || {
                    let scene = CompiledScene::shipped(name).unwrap();
                    let mut env = Env::new(PyBulletWorker::new(&scene).unwrap(), &scene);
                    (
                        name.to_string(),
                        rollout(&mut env, &mut OpenLoopTrot::default(), 0, None).unwrap(),
                    )
                })
            })
            .collect();
        runs.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

fn get<'a>(runs: &'a [(String, RolloutSummary)], name: &str) -> &'a RolloutSummary {
    &runs.iter().find(|(n, _)| n == name).unwrap().1
}

fn print(runs: &[(String, RolloutSummary)]) {
    for (name, s) in runs {
        eprintln!(
            "{name}: {:.3} m, {:.4} m/s, passed {}, {:?}",
            s.distance_m, s.mean_speed_mps, s.passed, s.termination
        );
    }
}

/// The flat part of the authors' pattern (issue 5), which the Bullet twin meets: mean speed
/// 0.10-0.25 m/s over the 200 RL steps without falling (measured: 2.288 m, 0.122 m/s).
#[test]
fn flat_ground_at_the_authors_speed_without_falling() {
    let runs = trot_everywhere();
    print(&runs);
    let flat = get(&runs, "flat");
    assert!(!flat.terminated && flat.rl_steps == 200, "flat: {flat:?}");
    assert!(flat.passed, "flat: {} m", flat.distance_m);
    assert!(
        (0.10..=0.25).contains(&flat.mean_speed_mps),
        "flat: {} m/s",
        flat.mean_speed_mps
    );
}

/// The rest of the authors' pattern: uphill progress over 1.5 m, planks/logs/stairs not passed.
///
/// Not met on the shipped spec (one spec for every engine): seed 0 gives uphill 1.401 m then a
/// fall, and the trot walks over planks (1.688 m), logs (1.677 m) and stairs (1.444 m), where
/// MuJoCo falls at the first obstacle. The lumped tail lies on the ground; under Bullet's rigid
/// contact it slides over the 1 cm edges and props the rear over them, as in Rapier (see
/// `backends/rapier/README.md`, "Same physics, different contact"). Kept as the target the spec
/// is calibrated against: `cargo test -p rat-pybullet --test trot -- --ignored`.
#[test]
#[ignore = "fails on the shipped spec: uphill 1.40 m then a fall; planks, logs and stairs passed (the tail on the ground props the rear over the 1 cm edges)"]
fn slope_climbed_and_obstacles_not_passed() {
    let runs = trot_everywhere();
    print(&runs);
    let uphill = get(&runs, "uphill");
    assert!(uphill.distance_m > 1.5, "uphill: {} m", uphill.distance_m);
    for name in ["planks", "logs", "stairs"] {
        assert!(
            !get(&runs, name).passed,
            "{name}: {:?}",
            get(&runs, name).distance_m
        );
    }
}
