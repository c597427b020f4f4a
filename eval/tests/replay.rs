//! Replays on every engine of this build (Rapier alone by default): the recorder leaves the
//! episode as it is, and what it records is the robot where the engine has it, in metres.

use rat_core::nalgebra::Point3;
use rat_core::rollout::rollout;
use rat_core::spec::{EnvSpec, Scene};
use rat_eval::evaluate::episode_scene;
use rat_eval::policy::PolicySource;
use rat_eval::registry::builtin;
use rat_eval::replay::{ReplayConfig, page, record};
use std::path::Path;

fn shipped_policy() -> PolicySource {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/policies/flat/policy.json");
    PolicySource::load(&file).unwrap()
}

#[test]
fn a_recorded_rollout_is_the_unrecorded_one_bit_for_bit() {
    let registry = builtin();
    let scene = Scene::shipped("planks").unwrap();
    for policy in [PolicySource::trot(), shipped_policy()] {
        let cfg = ReplayConfig {
            engines: registry.available(),
            seed: 3,
            rl_steps: Some(40),
            ..ReplayConfig::new(scene.clone(), EnvSpec::shipped(), policy.clone())
        };
        let rec = record(&registry, &cfg).unwrap();
        let compiled_scene =
            episode_scene(&scene, policy.env_spec(&EnvSpec::shipped()), Some(40)).unwrap();
        for run in &rec.runs {
            let mut env = registry
                .compile(run.engine, &compiled_scene)
                .unwrap()
                .env()
                .unwrap();
            let plain = rollout(&mut env, policy.instantiate().as_mut(), 3, None).unwrap();
            assert_eq!(run.summary, plain, "{} with {}", run.engine, policy.label);
            assert_eq!(
                format!("{:?}", run.summary.trajectory),
                format!("{:?}", plain.trajectory),
                "{}: the same trajectory, to the last bit",
                run.engine
            );
        }
    }
}

#[test]
fn the_recording_holds_the_robot_where_the_engine_has_it() {
    let registry = builtin();
    let cfg = ReplayConfig {
        engines: registry.available(),
        rl_steps: Some(40),
        ..ReplayConfig::new(
            Scene::shipped("flat").unwrap(),
            EnvSpec::shipped(),
            PolicySource::trot(),
        )
    };
    let rec = record(&registry, &cfg).unwrap();
    let model = rec.scene.model();
    let nb = model.bodies.len();
    // 40 RL steps of 47 physics steps of 2 ms = 3.76 s; a frame every 20 steps (25 Hz) from 0.
    assert_eq!(rec.stride, 20);
    assert!((rec.frame_rate_hz - 25.0).abs() < 1e-9);
    for run in &rec.runs {
        let e = run.engine;
        assert_eq!(run.frames(), 95, "{e}");
        assert!((run.frame_times_s[94] - 3.76).abs() < 1e-12, "{e}");
        assert_eq!(run.body_poses.len(), 95 * nb);
        assert_eq!(run.actions.len(), 40 * 4);
        assert!(
            (run.action_times_s[1] - 0.094).abs() < 1e-12,
            "{e}: one RL step is 94 ms"
        );
        for k in 0..run.frames() {
            let trunk = run.body_poses[k * nb];
            let imu = trunk * Point3::from(model.imu_position);
            let off = (imu.coords - run.imu_position_m[k]).norm();
            assert!(
                off < 1e-9,
                "{e} frame {k}: trunk frame and IMU {off:e} m apart"
            );
        }
        // The episode ends on frame 94: its forward distance is the summary's.
        let last = *run.forward_distance_m.last().unwrap();
        assert!(
            (last - run.summary.distance_m).abs() < 1e-9,
            "{e}: {last} m vs {} m",
            run.summary.distance_m
        );
        assert!(
            last > 0.2,
            "{e}: the trot walks 0.1 m/s or more, {last} m in 3.76 s"
        );
        // Standing at the gait start: every foot end point a foot radius (2 mm) above the
        // ground, within 2 mm; the contacts (where reported) on the ground.
        for (leg, z) in run.foot_heights_m[0].iter().enumerate() {
            assert!(
                (z - 0.002).abs() < 0.002,
                "{e}: foot {leg} at {:.2} mm",
                z * 1e3
            );
        }
        if let Some(off) = &run.contact_offsets {
            assert_eq!(off.len(), run.frames() + 1);
            let first = &run.contact_points_m[off[0] as usize..off[1] as usize];
            assert!(first.len() >= 4, "{e}: {} contacts standing", first.len());
            assert!(first.iter().all(|p| p.z.abs() < 0.003), "{e}: {first:?}");
        }
    }
    let json = page::to_json(&rec);
    assert_eq!(json["format"], "rat-replay/1");
    assert_eq!(json["model"]["bodies"].as_array().unwrap().len(), nb);
    assert_eq!(json["runs"].as_array().unwrap().len(), rec.runs.len());
    let dir = tempfile::tempdir().unwrap();
    let written = page::write(dir.path(), "replay", &rec).unwrap();
    let html = std::fs::read_to_string(&written.page).unwrap();
    assert_eq!(html.len(), written.page_bytes);
    assert!(!html.contains(page::MARKER));
    assert!(
        written.page_bytes < 1_000_000,
        "{} bytes",
        written.page_bytes
    );
}

#[test]
fn the_transfer_report_links_replays_of_its_notable_cells() {
    use rat_core::spec::TerrainSpec;
    use rat_eval::report::ReportSpecs;
    use rat_eval::transfer::{self, TransferConfig, replays};
    let registry = builtin();
    let cfg = TransferConfig {
        policies: vec![PolicySource::trot(), shipped_policy().with_run_label()],
        engines: registry.available(),
        specs: ReportSpecs {
            terrains: vec![
                TerrainSpec::named("flat").unwrap(),
                TerrainSpec::named("planks").unwrap(),
            ],
            ..ReportSpecs::shipped()
        },
        episodes: 2,
        rl_steps: Some(30),
        threads: 2,
    };
    let evaluation = transfer::evaluate(&registry, &cfg).unwrap();
    let notables = replays::notable(&evaluation, &cfg);
    let cells = &evaluation.report.cells;
    for (p, policy) in cfg.policies.iter().enumerate() {
        // The best and the worst cell of every policy are among the notable pairs.
        let mine: Vec<_> = cells.iter().filter(|c| c.policy == policy.label).collect();
        let best = mine
            .iter()
            .max_by(|a, b| a.mean_distance_m.total_cmp(&b.mean_distance_m))
            .unwrap();
        assert!(
            notables
                .iter()
                .any(|n| n.policy == p && n.terrain_name == best.terrain),
            "{}: best cell on {} missing",
            policy.label,
            best.terrain
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let before = serde_json::to_string(&evaluation.report).unwrap();
    let written =
        transfer::render::write_with_replays(dir.path(), &evaluation, &cfg, &registry).unwrap();
    assert_eq!(serde_json::to_string(&evaluation.report).unwrap(), before);
    assert_eq!(written.len(), notables.len());
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    for w in &written {
        let stem = w.notable.stem();
        assert!(
            md.contains(&format!("(replays/{stem}.html)")),
            "{stem} not linked"
        );
        assert!(w.files.page.is_file() && w.files.page_bytes < 5_000_000);
        // The replay is the report's episode of that seed on every engine, to the last bit.
        let rec: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&w.files.recording).unwrap()).unwrap();
        for (i, &engine) in cfg.engines.iter().enumerate() {
            let k = evaluation
                .keys
                .iter()
                .position(|key| {
                    key.policy == w.notable.policy
                        && key.engine == engine
                        && key.terrain == w.notable.terrain
                })
                .unwrap();
            let episode = &evaluation.records[k][w.notable.seed as usize].summary;
            assert_eq!(
                rec["runs"][i]["summary"]["distance_m"].as_f64().unwrap(),
                episode.distance_m,
                "{stem} on {engine}"
            );
        }
    }
    // Without the pages, the report gives the command of each.
    transfer::render::write(dir.path(), &evaluation, &cfg).unwrap();
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert_eq!(
        md.matches("`rat-bench replay --policy").count(),
        notables.len()
    );
}
