//! Clearance and posture figures on the default engine: the env's `PostureRecorder` (behind
//! `rollout --json` and `gait`) samples exactly what the open-loop harness samples, the figures are
//! physical, and the harness is deterministic.
#![cfg(feature = "rapier")]

use rat_core::engine::EngineId;
use rat_core::spec::{InitNoiseSpec, TerrainSpec};
use rat_eval::EvalError;
use rat_eval::open_loop::{
    OpenLoopPlan, OpenLoopStatus, OpenLoopTable, Twin, open_loop_episode, reference_scene,
};
use rat_eval::posture::{PostureFigures, percentile};
use rat_eval::registry::builtin;
use rat_eval::rollout::rollout_report;
use rat_policies::OpenLoopTrot;

const CLUSTERS: u32 = 40;

fn rigid_flat() -> rat_core::scene::CompiledScene {
    let (robot, mut env) = Twin::Rigid.specs();
    env.episode.init_noise = InitNoiseSpec::evaluation();
    env.episode.max_rl_steps = CLUSTERS;
    rat_core::scene::CompiledScene::new(
        rat_core::spec::Scene {
            robot,
            terrain: TerrainSpec::named("flat").unwrap(),
        },
        env,
    )
    .unwrap()
}

#[test]
fn the_env_recorder_samples_what_the_harness_samples() -> Result<(), EvalError> {
    let scene = rigid_flat();
    let compiled = builtin().compile(EngineId::Rapier, &scene)?;
    // The env's episode with the trot (a = 1) and the harness's bare stepping send the same
    // targets from the same start state: the physics, and so the samples, are the same.
    let r = rollout_report(compiled.as_ref(), &mut OpenLoopTrot::default(), "trot", 3)?;
    let ep = open_loop_episode(&mut compiled.env()?, 3, CLUSTERS)?;
    assert_eq!(r.summary.rl_steps, u64::from(CLUSTERS));
    let from_env = r.posture.expect("40 clusters are longer than a cycle");
    let from_harness = PostureFigures::of(&ep.samples).unwrap();
    assert_eq!(from_env, from_harness);
    // Every physics step from the second cycle on, four feet each.
    let n_step = u64::from(scene.cluster().n_step());
    let cycle = u64::from(scene.cluster().steps_per_cycle());
    let sampled = u64::from(CLUSTERS) * n_step - (cycle - 1);
    assert_eq!(from_env.samples as u64, sampled);
    assert_eq!(ep.samples.front_z.len() as u64, 2 * sampled);
    assert!(
        ep.samples.front_ten.is_empty(),
        "the rigid twin has no tendon"
    );
    assert_eq!(from_env.front_tendon_at_limit, None);
    Ok(())
}

#[test]
fn the_rigid_trot_on_flat_has_physical_clearance_and_posture() -> Result<(), EvalError> {
    let scene = rigid_flat();
    let compiled = builtin().compile(EngineId::Rapier, &scene)?;
    let ep = open_loop_episode(&mut compiled.env()?, 0, CLUSTERS)?;
    assert_eq!(
        ep.status,
        OpenLoopStatus::Stuck,
        "the finish line is 2 m away"
    );
    let p = PostureFigures::of(&ep.samples).unwrap();
    // Stance feet rest on the ground (their point within a few mm of it), swing feet lift by
    // 5-40 mm; the IMU rides 4-9 cm up, the trunk within 15 degrees of level.
    for (name, s) in [
        ("front", p.front_foot_height_m),
        ("hind", p.hind_foot_height_m),
    ] {
        assert!(s.p5 > -0.005 && s.p5 < 0.01, "{name} p5 {} m", s.p5);
        assert!(s.p95 > 0.005 && s.p95 < 0.04, "{name} p95 {} m", s.p95);
        assert!(s.p5 <= s.p50 && s.p50 <= s.p95);
    }
    assert!(
        p.imu_height_m.p5 > 0.04 && p.imu_height_m.p95 < 0.09,
        "{p:?}"
    );
    for a in [
        p.pitch_rad.p5,
        p.pitch_rad.p95,
        p.roll_rad.p5,
        p.roll_rad.p95,
    ] {
        assert!(a.abs() < 15f64.to_radians(), "{p:?}");
    }
    let gait_s = f64::from(CLUSTERS) * f64::from(scene.cluster().n_step()) * scene.timestep_s();
    assert!((ep.speed_mps - ep.distance_m / gait_s).abs() < 1e-12);
    Ok(())
}

#[test]
fn open_loop_episodes_are_bit_identical_for_a_seed() -> Result<(), EvalError> {
    let scene = rigid_flat();
    let compiled = builtin().compile(EngineId::Rapier, &scene)?;
    let a = open_loop_episode(&mut compiled.env()?, 5, 20)?;
    let mut env = compiled.env()?;
    // A different episode first, then the same seed on the same simulation.
    open_loop_episode(&mut env, 6, 5)?;
    let b = open_loop_episode(&mut env, 5, 20)?;
    assert_eq!(a, b);
    let c = open_loop_episode(&mut env, 6, 20)?;
    assert_ne!(a.distance_m, c.distance_m, "another seed is another start");
    Ok(())
}

#[test]
fn the_table_runs_a_cell_next_to_the_authors_model() -> Result<(), EvalError> {
    let reference = rat_eval::open_loop::AuthorsReference::shipped()?;
    let mut plan = OpenLoopPlan {
        engines: vec![EngineId::Rapier],
        twins: vec![Twin::Rigid],
        terrains: vec!["flat".into()],
        starts: 1,
        rl_steps: 10,
    };
    let t = OpenLoopTable::run(&builtin(), &plan, &reference, &mut |_| {})?;
    assert_eq!(t.cells.len(), 1);
    let s = t.cells[0].summary.as_ref().unwrap();
    assert_eq!(s.starts, 1);
    let md = t.markdown();
    assert!(md.contains("| flat | 10/0/0, 2.95 (2.94-2.96) |"), "{md}");
    assert!(md.contains("hind foot height p95 (mm) | 7.33 |"), "{md}");
    assert!(matches!(
        {
            plan.starts = 0;
            OpenLoopTable::run(&builtin(), &plan, &reference, &mut |_| {})
        },
        Err(EvalError::Config {
            field: "starts",
            ..
        })
    ));
    Ok(())
}

#[test]
fn the_reference_scenes_move_the_obstacles_to_the_authors_placement() {
    let shipped = TerrainSpec::named("planks").unwrap();
    let s = reference_scene(Twin::Faithful, "planks").unwrap();
    let moved = s.terrain();
    assert_eq!(moved.obstacles.len(), shipped.obstacles.len());
    for (a, b) in moved.obstacles.iter().zip(&shipped.obstacles) {
        assert!((a.position_m[0] - b.position_m[0] - 0.045).abs() < 1e-12);
    }
    assert!((moved.finish_line_x_m - shipped.finish_line_x_m - 0.045).abs() < 1e-12);
    assert_eq!(s.env().episode.init_noise, InitNoiseSpec::evaluation());
}

#[test]
fn percentiles_are_numpys_linear_ones() {
    let x = [4.0, 1.0, 3.0, 2.0];
    assert_eq!(percentile(&x, 0.0), 1.0);
    assert_eq!(percentile(&x, 100.0), 4.0);
    assert_eq!(percentile(&x, 50.0), 2.5);
    assert!((percentile(&x, 95.0) - 3.85).abs() < 1e-12);
    assert!(percentile(&[], 50.0).is_nan());
}

#[test]
fn the_faithful_twins_trace_places_the_feet_from_the_engines_poses() -> Result<(), EvalError> {
    let (robot, mut env_spec) = Twin::Faithful.specs();
    env_spec.episode.max_rl_steps = 30;
    let scene = rat_core::scene::CompiledScene::new(
        rat_core::spec::Scene {
            robot,
            terrain: TerrainSpec::named("flat").unwrap(),
        },
        env_spec,
    )?;
    let compiled = builtin().compile(EngineId::Rapier, &scene)?;
    let mut env = compiled.env()?;
    env.set_tracing(true);
    env.add_observer(rat_eval::posture::PostureRecorder::new(&scene));
    rat_core::rollout::rollout(&mut env, &mut OpenLoopTrot::default(), 2, None)?;
    let trace = env.trace().unwrap().to_vec();
    let posture = env
        .remove_observer::<rat_eval::posture::PostureRecorder>()
        .unwrap();
    assert!(trace.iter().all(|s| s.feet_world_m.is_some()));
    // The last sample's feet are the posture recorder's last foot points (same poses, same step).
    let last = trace.last().unwrap().feet_world_m.unwrap();
    let s = posture.samples();
    let n = s.front_z.len();
    assert_eq!([last[0].z, last[1].z], [s.front_z[n - 2], s.front_z[n - 1]]);
    assert_eq!([last[2].z, last[3].z], [s.hind_z[n - 2], s.hind_z[n - 1]]);
    // Joint angles alone (the passive joints at their start angles) misplace them by millimetres.
    let model = scene.model();
    let off = trace
        .iter()
        .map(|t| {
            let origin = t.body_position_m - t.orientation * model.imu_position;
            let kin = model.feet_in_trunk(&t.joint_positions);
            (0..4)
                .map(|i| (origin + t.orientation * kin[i] - t.feet_world_m.unwrap()[i]).norm())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    assert!(off > 0.001, "largest kinematic error {off} m");
    // The rigid twin's trace keeps the kinematic feet.
    let mut rigid = builtin().compile(EngineId::Rapier, &rigid_flat())?.env()?;
    rigid.set_tracing(true);
    rat_core::rollout::rollout(&mut rigid, &mut OpenLoopTrot::default(), 2, Some(3))?;
    assert!(
        rigid
            .trace()
            .unwrap()
            .iter()
            .all(|s| s.feet_world_m.is_none())
    );
    Ok(())
}
