//! The faithful twin (`models/robot/rat-faithful.toml`) in MuJoCo against the authors' own model
//! (`models/reference/authors-open-loop.json`, MuJoCo 3.17): the compiled tendon against its
//! closed form, and the open-loop trot's figures from noisy starts (the evaluation noise), with
//! the harness's definitions (`faithful_figures`). CI runs a 3-start subset; the full 10-start set
//! is the `faithful_reference` example (`cargo run --release -p rat-mujoco --example
//! faithful_reference`), whose output is committed in `models/reference/faithful-mujoco.txt`.
mod faithful_figures;

use faithful_figures::{describe, episodes, pct, pool, published};
use rat_core::scene::CompiledScene;
use rat_mujoco::MujocoBackend;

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

#[test]
fn flat_trot_matches_the_authors_model() {
    let eps = episodes("flat", 0..CI_STARTS, 200);
    eprintln!("{}", describe("flat", &eps));
    let r = published("flat");
    let speed_ref = 0.157; // issue 11; the published model's 0.156 m/s over its 201 clusters
    let speed = eps.iter().map(|e| e.speed_mps).sum::<f64>() / eps.len() as f64;
    assert!(
        eps.iter().all(|e| e.status == "passed"),
        "{}",
        describe("flat", &eps)
    );
    assert!(
        (speed / speed_ref - 1.0).abs() < 0.10,
        "flat speed {speed} m/s vs {speed_ref}"
    );
    let p = pool(&eps);
    let f = &r["flat_figures"];
    let hind95 = f["hind_foot_height_m"]["p95"].as_f64().unwrap();
    let front95 = f["front_foot_height_m"]["p95"].as_f64().unwrap();
    assert!(
        (pct(&p.hind_z, 95.0) - 0.0072).abs() < 0.002,
        "hind p95 {} (published {hind95})",
        pct(&p.hind_z, 95.0)
    );
    assert!(
        (pct(&p.front_z, 95.0) - 0.0211).abs() < 0.002,
        "front p95 {} (published {front95})",
        pct(&p.front_z, 95.0)
    );
    let imu = &f["imu_height_trot_m"];
    let mean = p.imu_z.iter().sum::<f64>() / p.imu_z.len() as f64;
    for (got, key) in [
        (mean, "mean"),
        (pct(&p.imu_z, 5.0), "p5"),
        (pct(&p.imu_z, 95.0), "p95"),
    ] {
        let want = imu[key].as_f64().unwrap();
        assert!(
            (got - want).abs() < 0.003,
            "IMU trot {key} {got} m vs {want} m"
        );
    }
    let stand = r["imu_height_stand_m_mean"].as_f64().unwrap();
    let got = eps.iter().map(|e| e.imu_stand_m).sum::<f64>() / eps.len() as f64;
    assert!(
        (got - stand).abs() < 0.003,
        "IMU standing {got} m vs {stand} m"
    );
}

#[test]
fn planks_and_stairs_stop_the_trot_standing() {
    for terrain in ["planks", "stairs"] {
        let eps = episodes(terrain, 0..CI_STARTS, 200);
        eprintln!("{}", describe(terrain, &eps));
        assert!(
            eps.iter().all(|e| e.status == "stuck"),
            "{}",
            describe(terrain, &eps)
        );
    }
}

#[test]
fn uphill_is_climbed_and_logs_stop_inside_the_authors_spread() {
    let eps = episodes("uphill", 0..CI_STARTS, 200);
    eprintln!("{}", describe("uphill", &eps));
    assert!(
        eps.iter().all(|e| e.status == "passed"),
        "{}",
        describe("uphill", &eps)
    );
    let eps = episodes("logs", 0..CI_STARTS, 200);
    eprintln!("{}", describe("logs", &eps));
    for e in &eps {
        assert_eq!(e.status, "stuck", "{}", describe("logs", &eps));
        assert!(
            (0.47..=1.4).contains(&e.distance_m),
            "{}",
            describe("logs", &eps)
        );
    }
}
