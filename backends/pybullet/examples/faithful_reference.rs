//! The faithful twin's open-loop figures on PyBullet on every terrain from 10 noisy starts
//! (seeds 0-9, the evaluation noise), against `models/reference/authors-open-loop.json`: the full
//! set of which `tests/faithful.rs` runs a 3-start subset (`rat_eval::open_loop`'s definitions).
//!
//!     cargo run --release -p rat-pybullet --example faithful_reference > models/reference/faithful-pybullet.txt
//!
//! (Per-start outcomes go to stderr.)
//!
//! `STARTS=N` runs N starts; `TERRAINS=flat,planks` a subset.
use rat_core::env::Env;
use rat_eval::open_loop::{
    AUTHORS_OFFSET_M, OpenLoopSummary, Twin, open_loop_episode, reference_scene,
};
use rat_pybullet::{PyBulletBackend, PyBulletModel, PyBulletOptions};
use std::sync::Arc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let starts: u64 = std::env::var("STARTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10)
        .max(1);
    let terrains =
        std::env::var("TERRAINS").unwrap_or_else(|_| "flat,planks,uphill,logs,stairs".into());
    println!(
        "# faithful twin (models/robot/rat-faithful.toml, models/env-faithful.toml), PyBullet 3.2.7 (default options: emulated servos, Dantzig, 200 iterations, contact softness mapped from the spec), open loop a = 1, seeds 0-{}, evaluation noise, obstacles +{} m (the authors' placement)",
        starts - 1,
        AUTHORS_OFFSET_M
    );
    for t in terrains.split(',') {
        let scene = reference_scene(Twin::Faithful, t)?;
        let model = Arc::new(PyBulletModel::compile(&scene, PyBulletOptions::default())?);
        let eps = (0..starts)
            .map(|seed| {
                let mut env = Env::new(PyBulletBackend::from_model(model.clone())?, &scene);
                open_loop_episode(&mut env, seed, 200)
            })
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(s) = OpenLoopSummary::of(t, &eps) {
            println!("{}", s.describe());
            for e in &eps {
                eprintln!("{t} seed {}: {} {:.3} m", e.seed, e.status, e.distance_m);
            }
        }
    }
    Ok(())
}
