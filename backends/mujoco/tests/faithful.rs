//! The faithful twin (`models/robot/rat-faithful.toml`) in MuJoCo against the authors' own model
//! (`models/reference/authors-open-loop.json`, MuJoCo 3.17): the compiled tendon against its
//! closed form, and the open-loop trot's figures from noisy starts (the evaluation noise), with
//! the harness's definitions (`rat_eval::open_loop`). CI runs a 3-start subset; the full 10-start
//! set is the `faithful_reference` example (`cargo run --release -p rat-mujoco --example
//! faithful_reference`), whose output is committed in `models/reference/faithful-mujoco.txt`.
use rat_core::scene::CompiledScene;
use rat_eval::open_loop::targets::flat_misses;
use rat_eval::open_loop::{
    AuthorsReference, OpenLoopEpisode, OpenLoopStatus, OpenLoopSummary, Twin, episodes_on,
    reference_scene,
};
use rat_mujoco::{MujocoBackend, MujocoModel};
use std::sync::Arc;

/// Starts of the CI subset.
const CI_STARTS: u64 = 3;

#[test]
fn mujoco_tendon_lengths_are_the_closed_form() {
    let scene = CompiledScene::faithful("flat").unwrap();
    let model = scene.model().clone();
    let mut b = MujocoBackend::new(&scene).unwrap();
    let mj = b.model().mj().clone();
    let qadr = |name: &str| {
        let id = mj
            .name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_JOINT, name)
            .unwrap();
        mj.jnt_qposadr()[id] as usize
    };
    // Reel and knee angles across their ranges: MuJoCo's spatial tendon (the published route)
    // against L = L_reel0 + s_r m2 + d(theta).
    for (m2, frac) in [(-0.5, 0.1), (0.0, 0.5), (0.7, 0.9), (1.5, 0.3)] {
        let knee_angle = |t: &rat_core::tendon::TendonModel| {
            let r = model.passive_joints[t.knee_joint].range_rad;
            r.0 + frac * (r.1 - r.0)
        };
        for t in &model.tendons {
            let (a, k) = (
                qadr(&model.joints[t.reel_joint].name),
                qadr(&model.passive_joints[t.knee_joint].name),
            );
            let q = b.data_mut().qpos_mut();
            q[a] = m2;
            q[k] = knee_angle(t);
        }
        b.forward().unwrap();
        for (i, t) in model.tendons.iter().enumerate() {
            let got = b.data().ten_length()[i];
            let want = t.closed_form.length_m(m2, knee_angle(t));
            assert!(
                (got - want).abs() < 1e-9,
                "{} at m2 = {m2} rad: MuJoCo {got} m, closed form {want} m",
                t.name
            );
        }
    }
}

#[test]
fn the_start_pose_is_inside_every_limit() {
    let scene = CompiledScene::faithful("flat").unwrap();
    let m = scene.model();
    for t in &m.tendons {
        let knee = &m.passive_joints[t.knee_joint];
        let m2 = scene.stand()[t.reel_joint];
        let l = t.closed_form.length_m(m2, knee.start_rad);
        assert!(
            l < t.length_max_m,
            "{}: {l} m at the start, max {} m",
            t.name,
            t.length_max_m
        );
    }
    for p in &m.passive_joints {
        assert!(
            p.range_rad.0 < p.start_rad && p.start_rad < p.range_rad.1,
            "{}",
            p.name
        );
    }
}

/// `starts` open-loop episodes of 200 clusters on `terrain` and their summary.
fn episodes(terrain: &str, starts: u64) -> (Vec<OpenLoopEpisode>, OpenLoopSummary) {
    let scene = reference_scene(Twin::Faithful, terrain).unwrap();
    let model = Arc::new(MujocoModel::new(&scene).unwrap());
    let eps = episodes_on(&scene, starts, 200, || {
        MujocoBackend::from_model(model.clone())
    })
    .unwrap();
    let summary = OpenLoopSummary::of(terrain, &eps).unwrap();
    eprintln!("{}", summary.describe());
    (eps, summary)
}

#[test]
fn flat_trot_matches_the_authors_model() {
    let (_, s) = episodes("flat", CI_STARTS);
    let r = AuthorsReference::shipped().unwrap();
    let misses = flat_misses(&s, r.terrain("flat").unwrap());
    assert!(misses.is_empty(), "{}\n{}", s.describe(), misses.join("\n"));
}

#[test]
fn planks_and_stairs_stop_the_trot_standing() {
    for terrain in ["planks", "stairs"] {
        let (_, s) = episodes(terrain, CI_STARTS);
        assert_eq!(s.stuck, s.starts, "{}", s.describe());
    }
}

#[test]
fn uphill_is_climbed_and_logs_stop_inside_the_authors_spread() {
    let (_, s) = episodes("uphill", CI_STARTS);
    assert_eq!(s.passed, s.starts, "{}", s.describe());
    let (eps, s) = episodes("logs", CI_STARTS);
    for e in &eps {
        assert_eq!(e.status, OpenLoopStatus::Stuck, "{}", s.describe());
        assert!((0.47..=1.4).contains(&e.distance_m), "{}", s.describe());
    }
}
