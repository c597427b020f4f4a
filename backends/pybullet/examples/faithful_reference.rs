//! The faithful twin's open-loop figures on PyBullet on every terrain from 10 noisy starts
//! (seeds 0-9, the evaluation noise), against `models/reference/authors-open-loop.json`: the full
//! set of which `tests/faithful.rs` runs a 3-start subset.
//!
//!     cargo run --release -p rat-pybullet --example faithful_reference > models/reference/faithful-pybullet.txt
//!
//! `STARTS=N` runs N starts; `TERRAINS=flat,planks` a subset.
#[path = "../tests/faithful_figures/mod.rs"]
mod faithful_figures;

fn main() {
    let starts: u64 = std::env::var("STARTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let terrains =
        std::env::var("TERRAINS").unwrap_or_else(|_| "flat,planks,uphill,logs,stairs".into());
    println!(
        "# faithful twin (models/robot/rat-faithful.toml, models/env-faithful.toml), PyBullet 3.2.7 (default options: emulated servos, Dantzig, 200 iterations, mapped contact softness), open loop a = 1, seeds 0-{}, evaluation noise, obstacles +{} m (the authors' placement)",
        starts - 1,
        faithful_figures::AUTHORS_OFFSET_M
    );
    for t in terrains.split(',') {
        let eps = faithful_figures::episodes(t, 0..starts, 200);
        println!("{}", faithful_figures::describe(t, &eps));
    }
}
