//! The faithful twin's open-loop figures on every terrain from 10 noisy starts (seeds 0-9, the
//! evaluation noise), against `models/reference/authors-open-loop.json`: the full set of which
//! `tests/faithful.rs` runs a 3-start subset. `rat-bench open-loop` prints the same figures for
//! every engine and both twins in one table.
//!
//!     cargo run --release -p rat-mujoco --example faithful_reference > models/reference/faithful-mujoco.txt
//!
//! `STARTS=N` runs N starts; `TERRAINS=flat,planks` a subset.
use rat_core::env::Env;
use rat_eval::open_loop::{
    AUTHORS_OFFSET_M, OpenLoopSummary, Twin, open_loop_episode, reference_scene,
};
use rat_mujoco::{MujocoBackend, MujocoModel};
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
        "# faithful twin (models/robot/rat-faithful.toml, models/env-faithful.toml), MuJoCo 3.17, open loop a = 1, seeds 0-{}, evaluation noise, obstacles +{} m (the authors' placement)",
        starts - 1,
        AUTHORS_OFFSET_M
    );
    for t in terrains.split(',') {
        let scene = reference_scene(Twin::Faithful, t)?;
        let model = Arc::new(MujocoModel::new(&scene)?);
        let eps = (0..starts)
            .map(|seed| {
                let mut env = Env::new(MujocoBackend::from_model(model.clone())?, &scene);
                open_loop_episode(&mut env, seed, 200)
            })
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(s) = OpenLoopSummary::of(t, &eps) {
            println!("{}", s.describe());
        }
    }
    Ok(())
}
