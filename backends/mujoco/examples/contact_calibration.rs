//! Fits MuJoCo's contact calibration (the impedance `d` of a compliant contact,
//! `rat_mujoco::contact::IMPEDANCE`) on the contact scenes only, and prints each scene's error
//! before (MuJoCo's default `d_max`, 0.95) and after.
//!
//! `cargo run -p rat-mujoco --example contact_calibration`

use rat_core::canonical::{ContactSceneKind, ContactSceneSpec, compare_contact};
use rat_core::testing::CONTACT_TIMESTEP_S;
use rat_mujoco::canonical::simulate_contact_with;
use rat_mujoco::contact::{IMPEDANCE, UNCALIBRATED_IMPEDANCE};

const G: f64 = 9.81;

/// Per scene: kind, analytic, measured, relative error.
type Rows = Vec<(ContactSceneKind, f64, f64, f64)>;

fn errors(d: f64) -> Result<Rows, Box<dyn std::error::Error>> {
    let mut out = vec![];
    for kind in ContactSceneKind::ALL {
        let spec = ContactSceneSpec::default_of(kind);
        let traj = simulate_contact_with(&spec, G, CONTACT_TIMESTEP_S, d)?;
        let c = compare_contact(&spec, G, &traj).ok_or("no measurement")?;
        out.push((kind, c.analytic, c.measured, c.relative_error));
    }
    Ok(out)
}

fn worst(e: &Rows) -> f64 {
    e.iter().map(|r| r.3.abs()).fold(0.0, f64::max)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut best = (f64::INFINITY, f64::NAN);
    for d in [0.5, 0.8, 0.9, 0.95] {
        let w = worst(&errors(d)?);
        println!("impedance {d}: worst |relative error| {w:.4}");
        if w < best.0 {
            best = (w, d);
        }
    }
    println!("fitted impedance {} (committed: {IMPEDANCE})", best.1);
    let (before, after) = (errors(UNCALIBRATED_IMPEDANCE)?, errors(IMPEDANCE)?);
    println!("| scene | analytic | before | error | after | error |");
    println!("|---|---:|---:|---:|---:|---:|");
    for (b, a) in before.iter().zip(&after) {
        println!(
            "| {} | {:.5} | {:.5} | {:+.2} % | {:.5} | {:+.2} % |",
            b.0.name(),
            b.1,
            b.2,
            100.0 * b.3,
            a.2,
            100.0 * a.3
        );
    }
    Ok(())
}
