//! Fits Bullet's contact calibration (`rat_pybullet::contact::CALIBRATION`: the push-out per
//! error reduction and the restitution gain) on the bounce scene only, and prints each contact
//! scene's error before (`UNCALIBRATED`: no restitution) and after.
//!
//! `cargo run -p rat-pybullet --example contact_calibration`

use rat_core::canonical::{ContactSceneKind, ContactSceneSpec, compare_contact};
use rat_core::spec::NormalContact;
use rat_core::testing::CONTACT_TIMESTEP_S;
use rat_pybullet::canonical::simulate_contact_with;
use rat_pybullet::contact::{CALIBRATION, Calibration, UNCALIBRATED};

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
    // Rebound without restitution (Bullet's push-out) and with restitution e at gain 1.
    let unit = Calibration {
        push_out_per_erp: 0.0,
        restitution_gain: 1.0,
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
    let (target, e0) = bounce(&UNCALIBRATED)?;
    let (_, e1) = bounce(&unit)?;
    let spec = ContactSceneSpec::default_of(ContactSceneKind::Bounce);
    let NormalContact::Compliant {
        natural_frequency_hz,
        damping_ratio,
    } = spec.normal
    else {
        return Err("the bounce scene is compliant".into());
    };
    let omega = 2.0 * std::f64::consts::PI * natural_frequency_hz;
    let (k, b) = (
        spec.mass_kg * omega * omega,
        2.0 * damping_ratio * spec.mass_kg * omega,
    );
    let erp = CONTACT_TIMESTEP_S * k / (CONTACT_TIMESTEP_S * k + b);
    println!(
        "fitted push-out per erp {:.4}, restitution gain {:.4} (committed: {}, {}); worst |relative error| {:.4}",
        e0 / erp,
        (e1 - e0) / target,
        CALIBRATION.push_out_per_erp,
        CALIBRATION.restitution_gain,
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
