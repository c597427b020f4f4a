//! The faithful twin's open-loop figures on Rapier on every terrain from 10 noisy starts (seeds
//! 0-9, the evaluation noise), against `models/reference/authors-open-loop.json`: the full set of
//! which `tests/faithful.rs` runs a 3-start subset.
//!
//!     cargo run --release -p rat-rapier --example faithful_reference > models/reference/faithful-rapier.txt
//!
//! `STARTS=N` runs N starts; `TERRAINS=flat,planks` a subset. For measurements, `SUBSTEPS=N` and
//! `PGS=N` change the solver's substeps and PGS sweeps, `CONTACT=dynamic` (or `settings`) the
//! mapping of the contact softness ([`rat_rapier::FaithfulContact`]), `PASSIVE_ARMATURE=0` drops
//! the knees' and ankles' armature from the spec.
use rat_core::env::Env;
use rat_eval::open_loop::{
    AUTHORS_OFFSET_M, OpenLoopSummary, Twin, open_loop_episode, reference_scene,
};
use rat_rapier::{FaithfulContact, RapierBackend, RapierModel, RapierSettings};
use std::sync::Arc;

/// The default settings, changed by `SUBSTEPS`, `PGS` and `CONTACT`.
fn settings() -> RapierSettings {
    let var = |k: &str| std::env::var(k).ok().and_then(|v| v.parse().ok());
    let mut s = RapierSettings::default();
    if let Some(n) = var("SUBSTEPS") {
        s.substeps = n;
    }
    if let Some(n) = var("PGS") {
        s.pgs_iterations = n;
    }
    match std::env::var("CONTACT").as_deref() {
        Ok("dynamic") => s.faithful_contact = FaithfulContact::DynamicFrequency,
        Ok("settings") => s.faithful_contact = FaithfulContact::Settings,
        _ => {}
    }
    s
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let starts: u64 = std::env::var("STARTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10)
        .max(1);
    let terrains =
        std::env::var("TERRAINS").unwrap_or_else(|_| "flat,planks,uphill,logs,stairs".into());
    let s = settings();
    println!(
        "# faithful twin (models/robot/rat-faithful.toml, models/env-faithful.toml), Rapier 0.36.1 ({} substep(s) x {} PGS sweeps, contact {:?}), open loop a = 1, seeds 0-{}, evaluation noise, obstacles +{} m (the authors' placement)",
        s.substeps,
        s.pgs_iterations,
        s.faithful_contact,
        starts - 1,
        AUTHORS_OFFSET_M
    );
    for t in terrains.split(',') {
        let mut scene = reference_scene(Twin::Faithful, t)?;
        if std::env::var("PASSIVE_ARMATURE").as_deref() == Ok("0") {
            let mut robot = scene.robot().clone();
            if let Some(f) = robot.faithful.as_mut() {
                for leg in [&mut f.front, &mut f.hind] {
                    leg.knee.armature_kgm2 = 0.0;
                    leg.ankle.armature_kgm2 = 0.0;
                }
            }
            scene = scene.with_robot(robot)?;
        }
        let model = Arc::new(RapierModel::new(&scene, s)?);
        let eps = (0..starts)
            .map(|seed| {
                let mut env = Env::new(RapierBackend::from_model(model.clone()), &scene);
                open_loop_episode(&mut env, seed, 200)
            })
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(s) = OpenLoopSummary::of(t, &eps) {
            println!("{}", s.describe());
        }
    }
    Ok(())
}
