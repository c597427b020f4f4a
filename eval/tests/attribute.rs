//! Gap attribution on real physics (Rapier): cases with a known answer.

use rat_core::engine::EngineId;
use rat_core::spec::{EnvSpec, RobotSpec, TerrainSpec};
use rat_eval::attribute::{AttributionConfig, Factor, Side, attribute};
use rat_eval::policy::PolicySource;
use rat_eval::registry::builtin;

fn config(to: Side, factors: Option<Vec<Factor>>) -> AttributionConfig {
    AttributionConfig {
        policy: PolicySource::trot(),
        from: Side {
            engine: EngineId::Rapier,
            robot: RobotSpec::shipped(),
        },
        to,
        terrain: TerrainSpec::named("flat").unwrap(),
        env: EnvSpec::shipped(),
        factors,
        episodes: 3,
        first_seed: 0,
        rl_steps: Some(30),
        threads: 2,
    }
}

/// Two configurations that differ only in the timestep: the whole gap lands on the timestep, seed
/// by seed, and the engine and contact (equal on both ends) get exactly nothing.
#[test]
fn a_timestep_only_difference_lands_on_the_timestep() {
    let mut to = Side {
        engine: EngineId::Rapier,
        robot: RobotSpec::shipped(),
    };
    to.robot.simulation.timestep_s = 0.004;
    let cfg = config(
        to,
        Some(vec![Factor::Engine, Factor::Timestep, Factor::Contact]),
    );
    let a = attribute(&builtin(), &cfg, &mut |_| {}).unwrap();
    // 30 clusters of the trot walk about 0.4 m; 4 ms steps change that by millimetres at least.
    assert!(
        a.gap.distance_m.mean.abs() > 1e-3,
        "gap {} m",
        a.gap.distance_m.mean
    );
    assert_eq!(a.share(Factor::Engine).unwrap().distance_m.mean, 0.0);
    assert_eq!(a.share(Factor::Contact).unwrap().distance_m.mean, 0.0);
    let t = a.share(Factor::Timestep).unwrap();
    assert!((t.distance_m.mean - a.gap.distance_m.mean).abs() < 1e-12);
    assert_eq!(
        t.fraction_of_distance_gap.map(|f| (f - 1.0).abs() < 1e-12),
        Some(true)
    );
    // 8 coalitions, but only the timestep changes the configuration: 2 evaluations.
    assert_eq!(a.coalitions.len(), 8);
    assert_eq!(a.evaluations, 2);
    assert_eq!(a.episodes_run, 6);
    for (c, want) in a.coalitions.iter().zip([0, 0, 1, 1, 0, 0, 1, 1]) {
        let end = if want == 0 { &a.source } else { &a.target };
        assert_eq!(c.distances_m, end.distances_m);
    }
}

/// Two real differences (timestep and friction) with an interaction: the shares sum to the gap,
/// each coalition's figures are those of a direct evaluation of its configuration, and the run is
/// deterministic.
#[test]
fn shares_of_two_factors_sum_to_the_gap_and_coalitions_are_real_configurations() {
    let mut to = Side {
        engine: EngineId::Rapier,
        robot: RobotSpec::shipped(),
    };
    to.robot.simulation.timestep_s = 0.004;
    to.robot.contact.foot_friction.sliding = 0.3;
    to.robot.contact.body_friction.sliding = 0.3;
    let cfg = config(to.clone(), None);
    let registry = builtin();
    let a = attribute(&registry, &cfg, &mut |_| {}).unwrap();
    assert_eq!(a.factors, vec![Factor::Timestep, Factor::Contact]);
    assert_eq!(a.equal, vec![Factor::Engine, Factor::Servo, Factor::Body]);
    assert!(a.efficiency_residual_m().abs() < 1e-12);
    assert!(
        a.gap
            .distance_m
            .contains(a.shares.iter().map(|s| s.distance_m.mean).sum()),
        "{:?}",
        a.gap
    );
    // The coalition {contact} is the source robot with the target's frictions.
    let mut only_contact = cfg.from.clone();
    only_contact.robot.contact = to.robot.contact;
    let direct = rat_eval::attribute::evaluate_side(&registry, &cfg, &only_contact).unwrap();
    let direct: Vec<f64> = direct.iter().map(|e| e.distance_m).collect();
    assert_eq!(a.coalitions[0b10].distances_m, direct);
    let again = attribute(&registry, &cfg, &mut |_| {}).unwrap();
    assert_eq!(again.shares, a.shares);
    assert_eq!(again.coalitions, a.coalitions);
}

#[test]
fn bad_factor_lists_are_refused() {
    let same = Side {
        engine: EngineId::Rapier,
        robot: RobotSpec::shipped(),
    };
    let e = attribute(&builtin(), &config(same.clone(), None), &mut |_| {}).unwrap_err();
    assert!(e.to_string().contains("nothing to attribute"), "{e}");
    let e = attribute(
        &builtin(),
        &config(same, Some(vec![Factor::Timestep, Factor::Timestep])),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("each factor at most once"), "{e}");
}
