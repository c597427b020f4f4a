//! The open-loop trot (a = 1, the default gait, 200 RL steps) against the authors' results:
//! flat 2.95 m (0.157 m/s), uphill 2.53 m, stuck at the first obstacle of planks (0.37 m), logs
//! (0.64 m) and stairs (0.47 m). What `rat-bench rollout --backend mujoco --policy trot` runs.
use rat_core::Env;
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::spec::{EnvSpec, Scene};
use rat_mujoco::MujocoBackend;
use rat_policies::OpenLoopTrot;

fn trot(terrain: &str) -> RolloutSummary {
    let scene = Scene::shipped(terrain).unwrap();
    let mut env = Env::new(
        MujocoBackend::new(&scene).unwrap(),
        &scene,
        &EnvSpec::shipped(),
    )
    .unwrap();
    let s = rollout(&mut env, &mut OpenLoopTrot::default(), 0, None).unwrap();
    eprintln!(
        "{terrain}: {:.3} m, {:.4} m/s, passed {}, terminated {} ({:?})",
        s.distance_m, s.mean_speed_mps, s.passed, s.terminated, s.termination
    );
    s
}

#[test]
fn flat_walks_at_the_authors_speed_without_falling() {
    let s = trot("flat");
    assert_eq!(
        s.rl_steps, 200,
        "the episode ended early: {:?}",
        s.termination
    );
    assert!(s.truncated && !s.terminated, "{:?}", s.termination);
    assert!(
        (0.10..=0.25).contains(&s.mean_speed_mps),
        "flat mean speed {} m/s",
        s.mean_speed_mps
    );
    assert!(s.passed);
}

#[test]
fn uphill_climbs_more_than_1_5_m() {
    let s = trot("uphill");
    assert!(s.distance_m > 1.5, "uphill progress {} m", s.distance_m);
}

#[test]
fn planks_logs_and_stairs_are_not_passed() {
    for terrain in ["planks", "logs", "stairs"] {
        let s = trot(terrain);
        assert!(!s.passed, "{terrain}: passed with {} m", s.distance_m);
    }
}
