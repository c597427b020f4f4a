//! The open-loop trot (a = 1 on every leg, 200 RL steps, seed 0) on the five terrains, as
//! `rat-bench rollout --backend pybullet --terrain T --policy trot` runs it, one worker process
//! per terrain (threads own the workers, so the rollouts use every core).
use rat_core::env::Env;
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::spec::{EnvSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;
use rat_pybullet::PyBulletWorker;

fn trot_everywhere() -> Vec<(String, RolloutSummary)> {
    std::thread::scope(|s| {
        let runs: Vec<_> = TerrainSpec::NAMES
            .iter()
            .map(|name| {
                s.spawn(move || {
                    let scene = Scene::shipped(name).unwrap();
                    let mut env = Env::new(
                        PyBulletWorker::new(&scene).unwrap(),
                        &scene,
                        &EnvSpec::shipped(),
                    )
                    .unwrap();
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

/// The authors' pattern the twin must reproduce (issue 5): flat 0.10-0.25 m/s without falling,
/// uphill progress over 1.5 m, planks/logs/stairs not passed (the robot may stop or fall there).
#[test]
fn trot_reproduces_the_authors_pattern() {
    let runs = trot_everywhere();
    for (name, s) in &runs {
        eprintln!(
            "{name}: {:.3} m, {:.4} m/s, passed {}, {:?}",
            s.distance_m, s.mean_speed_mps, s.passed, s.termination
        );
    }
    let flat = get(&runs, "flat");
    assert!(!flat.terminated && flat.rl_steps == 200, "flat: {flat:?}");
    assert!(
        (0.10..=0.25).contains(&flat.mean_speed_mps),
        "flat: {} m/s",
        flat.mean_speed_mps
    );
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
