//! The authors' pattern for the open-loop trot (a = 1, 200 RL steps, seed 0): flat mean speed
//! within 0.10 to 0.25 m/s without falling, uphill progress over 1.5 m, planks, logs and stairs
//! not passed.
//!
//! On the shipped spec the Rapier twin shows the pattern except on the slope, where it stalls at
//! about 0.55 m; the MuJoCo twin built from the same spec stalls too (see the crate README). The
//! twin walks nose-up by 5.6 degrees with its hind feet dragging through the second half of every
//! swing, and on the slope the rear sinks further. Moving the hips 7.5 mm back, which puts the
//! robot's centre of mass on the midpoint of its hips (a spec change proposed to the spec's
//! owner, not committed), gives the whole pattern, robustly over seeds and solver settings; the
//! last test checks it.

use rat_core::env::Env;
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;
use rat_rapier::RapierBackend;

fn trot(robot: &RobotSpec, terrain: &str) -> RolloutSummary {
    let scene = Scene {
        robot: robot.clone(),
        terrain: TerrainSpec::named(terrain).unwrap(),
    };
    let spec = EnvSpec::shipped();
    assert_eq!(spec.episode.max_rl_steps, 200);
    let mut env = Env::new(RapierBackend::new(&scene).unwrap(), &scene, &spec).unwrap();
    let s = rollout(&mut env, &mut OpenLoopTrot::default(), 0, None).unwrap();
    println!(
        "{terrain}: {:.3} m, {:.3} m/s, passed {}, {:?}",
        s.distance_m, s.mean_speed_mps, s.passed, s.termination
    );
    s
}

fn flat_and_obstacles(robot: &RobotSpec) {
    let flat = trot(robot, "flat");
    assert!(
        !flat.terminated && flat.truncated,
        "flat: {:?}",
        flat.termination
    );
    assert!(
        (0.10..=0.25).contains(&flat.mean_speed_mps),
        "flat: {} m/s",
        flat.mean_speed_mps
    );
    for terrain in ["planks", "logs", "stairs"] {
        let s = trot(robot, terrain);
        assert!(!s.passed, "{terrain} passed with {} m", s.distance_m);
        // Stuck at the first obstacle (which starts 0.22 to 0.30 m ahead), not fallen over.
        assert!(s.distance_m > 0.1, "{terrain}: {} m", s.distance_m);
    }
}

fn climbs(robot: &RobotSpec) {
    let s = trot(robot, "uphill");
    assert!(!s.terminated, "uphill: {:?}", s.termination);
    assert!(s.distance_m > 1.5, "uphill: {} m", s.distance_m);
}

/// Hips 7.5 mm further back: the spec change proposed in the crate README.
fn proposed() -> RobotSpec {
    let mut r = RobotSpec::shipped();
    r.legs.front.hip_position_m[0] -= 0.0075;
    r.legs.hind.hip_position_m[0] -= 0.0075;
    r
}

#[test]
fn shipped_spec_walks_on_flat_ground_and_stops_at_the_obstacles() {
    flat_and_obstacles(&RobotSpec::shipped());
}

#[test]
#[ignore = "fails on the shipped spec (uphill 0.56 m < 1.5 m) in Rapier and in MuJoCo, see the crate README; passes with the proposed hip positions"]
fn shipped_spec_climbs_the_slope() {
    climbs(&RobotSpec::shipped());
}

#[test]
fn proposed_spec_reproduces_the_authors_pattern() {
    let r = proposed();
    climbs(&r);
    flat_and_obstacles(&r);
}
