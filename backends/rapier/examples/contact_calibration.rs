//! Fits Rapier's contact calibration (`rat_rapier::contact::CALIBRATION`: the restitution scale)
//! on the contact scenes only, and prints each scene's error before (`UNCALIBRATED`: no
//! restitution) and after.
//!
//! `cargo run -p rat-rapier --example contact_calibration`

use rat_core::canonical::{ContactSceneKind, ContactSceneSpec, compare_contact};
use rat_core::testing::CONTACT_TIMESTEP_S;
use rat_rapier::canonical::simulate_contact_with;
use rat_rapier::contact::{CALIBRATION, Calibration, UNCALIBRATED};

const G: f64 = 9.81;

/// Per scene: kind, analytic, measured, relative error.
type Rows = Vec<(ContactSceneKind, f64, f64, f64)>;

fn errors(d: &Calibration) -> Result<Rows, Box<dyn std::error::Error>> {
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
    // Restitution scale: one secant step from 1 on the bounce scene.
    let unit = Calibration {
        restitution_scale: 1.0,
        ..UNCALIBRATED
    };
    let bounce = |c: &Calibration| -> Result<(f64, f64), Box<dyn std::error::Error>> {
        let e = errors(c)?;
        let b = e
            .iter()
            .find(|r| r.0 == ContactSceneKind::Bounce)
            .ok_or("no bounce")?;
        Ok((b.1, b.2))
    };
    let (target, got) = bounce(&unit)?;
    println!(
        "fitted restitution scale {:.4} (committed: {}); worst |relative error| {:.4}",
        target / got,
        CALIBRATION.restitution_scale,
        worst(&errors(&CALIBRATION)?)
    );
    let (before, after) = (errors(&UNCALIBRATED)?, errors(&CALIBRATION)?);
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
