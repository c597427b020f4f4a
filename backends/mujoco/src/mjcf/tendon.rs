//! The faithful twin's tendons and constraint softness in MJCF.

use super::{check_finite, esc, num};
use rat_core::error::BackendError;
use rat_core::model::RobotModel;
use rat_core::spec::Softness;
use std::fmt::Write;

pub(super) fn solref(s: &Softness) -> String {
    format!("{} {}", num(s.time_constant_s), num(s.damping_ratio))
}

pub(super) fn solimp(s: &Softness) -> String {
    format!(
        "{} {} {} {} {}",
        num(s.impedance_min),
        num(s.impedance_max),
        num(s.width_m),
        num(s.midpoint),
        num(s.power)
    )
}

/// The faithful twin's leg tendons as spatial tendons on their published route: the anchor on the
/// reel, the reel cylinder wrapped on the side of the side site, the router on the hip axis, the
/// pickup on the shank; a length limit `[0, length_max]` with the spec's softness.
pub(super) fn write_tendons(out: &mut String, model: &RobotModel) -> Result<(), BackendError> {
    if model.tendons.is_empty() {
        return Ok(());
    }
    let _ = writeln!(out, "  <tendon>");
    for t in &model.tendons {
        let r = &t.route;
        check_finite(&format!("tendon {} length", t.name), &[t.length_max_m])?;
        let site = |i: usize| esc(&model.sites[i].name);
        let _ = writeln!(
            out,
            r#"    <spatial name="{}" limited="true" range="0 {}" solreflimit="{}" solimplimit="{}" width="0.0005" rgba="0.9 0.2 0.2 1">"#,
            esc(&t.name),
            num(t.length_max_m),
            solref(&t.limit_softness),
            solimp(&t.limit_softness),
        );
        let _ = writeln!(out, r#"      <site site="{}"/>"#, site(r.anchor_site));
        let _ = writeln!(
            out,
            r#"      <geom geom="{}" sidesite="{}"/>"#,
            esc(&model.bodies[r.reel_body].geoms[r.reel_geom].name),
            site(r.side_site)
        );
        let _ = writeln!(out, r#"      <site site="{}"/>"#, site(r.router_site));
        let _ = writeln!(out, r#"      <site site="{}"/>"#, site(r.pickup_site));
        let _ = writeln!(out, "    </spatial>");
    }
    let _ = writeln!(out, "  </tendon>");
    Ok(())
}
