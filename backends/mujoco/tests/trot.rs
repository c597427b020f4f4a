//! The open-loop trot (a = 1, the default gait, 200 RL steps, seed 0: exactly what
//! `rat-bench rollout --backend mujoco --terrain T --policy trot` runs) against the authors'
//! results: flat 2.95 m (0.157 m/s), uphill 2.53 m, stuck at the first obstacle of planks
//! (0.37 m), logs (0.64 m) and stairs (0.47 m).
//!
//! The required pattern: flat 0.10 to 0.25 m/s without falling, uphill progress over 1.5 m,
//! planks, logs and stairs not passed. The light rigid twin's trot is chaotic (the stance/swing
//! switches of the polar foot curve hit the ground hard): from starts perturbed by 2 mm, 0.02 rad
//! of yaw and 0.01 rad per joint, flat holds in 12 of 12 runs, while uphill exceeds 1.5 m in about
//! half and the obstacles stop the robot in 7 to 10 of 12 (see the `trot_report` example with
//! `SEEDS=12`). These tests pin the unperturbed start the CLI reports.
use rat_core::Env;
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::scene::CompiledScene;
use rat_mujoco::MujocoBackend;
use rat_policies::OpenLoopTrot;

fn trot(terrain: &str) -> RolloutSummary {
    let scene = CompiledScene::shipped(terrain).unwrap();
    let mut env = Env::new(MujocoBackend::new(&scene).unwrap(), &scene);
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
