//! Making Bullet's friction combination produce the spec's pair rule.
//!
//! The spec (MuJoCo's rule) gives a contact pair the larger of the two geoms' coefficients:
//! `mu_pair = max(mu_a, mu_b)` for sliding, torsional and rolling friction alike
//! ([`Friction::combine`]). Bullet instead combines per-object values as
//!
//! - sliding: `mu_pair = f_a f_b` (`btManifoldResult::calculateCombinedFriction`),
//! - spinning (torsional): `s_pair = s_a f_b + s_b f_a`,
//! - rolling: `r_pair = r_a f_b + r_b f_a`,
//!
//! with per-link (not per-shape) values. [`plan`] finds per-object values whose Bullet combination
//! equals the spec's rule for *every* robot/terrain pair: it fixes the first terrain value to 1,
//! solves the robot values from it and the other terrain values from the first robot value, gives
//! the torsional/rolling terms to one side only, and then checks every pair. For the shipped specs
//! (ground and obstacles 1.0, robot body 1.0, feet 1.4) this is simply: terrain 1.0 with zero
//! spinning and rolling friction, every robot link its own spec value, so the foot on the ground
//! gets 1.4 x 1.0 = 1.4 = max(1.4, 1.0). When no such values exist (terrain frictions that
//! straddle the robot's, e.g. one obstacle slipperier and another grippier than the feet), [`plan`]
//! fails instead of silently simulating another friction. Robot-robot pairs do not occur
//! (self-collision is off).

use rat_core::spec::{Friction, FrictionCombine};

/// Per-object friction values as Bullet takes them (`changeDynamics(lateralFriction,
/// spinningFriction, rollingFriction)`); sliding is dimensionless, spinning and rolling in m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BulletFriction {
    /// `lateralFriction`.
    pub lateral: f64,
    /// `spinningFriction` (m).
    pub spinning: f64,
    /// `rollingFriction` (m).
    pub rolling: f64,
}

impl BulletFriction {
    /// The pair value Bullet computes for `self` against `other`.
    pub fn combine(&self, other: &BulletFriction) -> Friction {
        Friction {
            sliding: self.lateral * other.lateral,
            torsional: self.spinning * other.lateral + other.spinning * self.lateral,
            rolling: self.rolling * other.lateral + other.rolling * self.lateral,
        }
    }
}

/// Per-object values for the robot's and the terrain's friction classes.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionPlan {
    /// One entry per robot friction given to [`plan`], same order.
    pub robot: Vec<BulletFriction>,
    /// One entry per terrain friction given to [`plan`], same order.
    pub terrain: Vec<BulletFriction>,
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-12)
}

/// Values such that Bullet's combination of every robot/terrain pair equals
/// `robot[i].combine(terrain[j])` (the spec's max rule).
///
/// # Errors
/// A message naming the pair that Bullet's product rule cannot represent, or an empty side.
pub fn plan(robot: &[Friction], terrain: &[Friction]) -> Result<FrictionPlan, String> {
    plan_with(robot, terrain, Friction::COMBINE)
}

/// Values such that Bullet's combination of every robot/terrain pair equals
/// `robot[i].combine_with(terrain[j], rule)` (the same construction as [`plan`]; the product
/// rule, `Multiply`, always has a plan for sliding friction).
///
/// # Errors
/// A message naming the pair that Bullet's product rule cannot represent, or an empty side.
pub fn plan_with(
    robot: &[Friction],
    terrain: &[Friction],
    rule: FrictionCombine,
) -> Result<FrictionPlan, String> {
    let (Some(r0), Some(t0)) = (robot.first(), terrain.first()) else {
        return Err("friction plan needs at least one robot and one terrain friction".into());
    };
    let want = |i: usize, j: usize| robot[i].combine_with(terrain[j], rule);
    // Sliding: t'_0 = 1, r'_i = rule(r_i, t_0), t'_j = rule(r_0, t_j) / r'_0.
    let robot_lat: Vec<f64> = robot
        .iter()
        .map(|r| r.combine_with(*t0, rule).sliding)
        .collect();
    let terrain_lat: Vec<f64> = terrain
        .iter()
        .map(|t| r0.combine_with(*t, rule).sliding / robot_lat[0])
        .collect();
    if robot_lat
        .iter()
        .chain(&terrain_lat)
        .any(|v| !(v.is_finite() && *v > 0.0))
    {
        return Err(
            "sliding friction must be positive on both sides for Bullet's product rule".into(),
        );
    }
    // Torsional and rolling: all on one side, `x_pair = x_side * f_other`.
    let one_sided = |get: fn(&Friction) -> f64| -> Option<(Vec<f64>, Vec<f64>)> {
        let on_robot: Vec<f64> = (0..robot.len())
            .map(|i| get(&want(i, 0)) / terrain_lat[0])
            .collect();
        let ok = (0..robot.len()).all(|i| {
            (0..terrain.len()).all(|j| close(on_robot[i] * terrain_lat[j], get(&want(i, j))))
        });
        if ok {
            return Some((on_robot, vec![0.0; terrain.len()]));
        }
        let on_terrain: Vec<f64> = (0..terrain.len())
            .map(|j| get(&want(0, j)) / robot_lat[0])
            .collect();
        let ok = (0..robot.len()).all(|i| {
            (0..terrain.len()).all(|j| close(on_terrain[j] * robot_lat[i], get(&want(i, j))))
        });
        ok.then(|| (vec![0.0; robot.len()], on_terrain))
    };
    let (rs, ts) = one_sided(|f| f.torsional).ok_or(
        "torsional friction pairs cannot be represented by Bullet's spinning-friction rule",
    )?;
    let (rr, tr) = one_sided(|f| f.rolling)
        .ok_or("rolling friction pairs cannot be represented by Bullet's rolling-friction rule")?;
    let out = FrictionPlan {
        robot: (0..robot.len())
            .map(|i| BulletFriction {
                lateral: robot_lat[i],
                spinning: rs[i],
                rolling: rr[i],
            })
            .collect(),
        terrain: (0..terrain.len())
            .map(|j| BulletFriction {
                lateral: terrain_lat[j],
                spinning: ts[j],
                rolling: tr[j],
            })
            .collect(),
    };
    for (i, r) in out.robot.iter().enumerate() {
        for (j, t) in out.terrain.iter().enumerate() {
            let (got, w) = (r.combine(t), want(i, j));
            if !(close(got.sliding, w.sliding)
                && close(got.torsional, w.torsional)
                && close(got.rolling, w.rolling))
            {
                return Err(format!(
                    "Bullet's product rule cannot give robot friction {:?} on terrain friction {:?} the pair value {:?} ({} rule); closest is {got:?}",
                    robot[i],
                    terrain[j],
                    w,
                    rule.name()
                ));
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(s: f64, t: f64, r: f64) -> Friction {
        Friction {
            sliding: s,
            torsional: t,
            rolling: r,
        }
    }

    #[test]
    fn shipped_values_give_the_max_rule() {
        let robot = [f(1.0, 0.005, 0.0001), f(1.4, 0.005, 0.0001)];
        let ground = [f(1.0, 0.005, 0.0001)];
        let p = plan(&robot, &ground).unwrap();
        assert_eq!(p.terrain[0].lateral, 1.0);
        let foot = p.robot[1].combine(&p.terrain[0]);
        assert!((foot.sliding - 1.4).abs() < 1e-15);
        assert!((foot.torsional - 0.005).abs() < 1e-15);
        assert!((foot.rolling - 0.0001).abs() < 1e-15);
    }

    #[test]
    fn terrain_grippier_than_the_robot_is_representable() {
        let robot = [f(0.5, 0.0, 0.0), f(0.8, 0.0, 0.0)];
        let terrain = [f(1.2, 0.01, 0.0), f(2.0, 0.02, 0.0)];
        let p = plan(&robot, &terrain).unwrap();
        for (i, r) in p.robot.iter().enumerate() {
            for (j, t) in p.terrain.iter().enumerate() {
                let want = robot[i].combine(terrain[j]);
                let got = r.combine(t);
                assert!(
                    (got.sliding - want.sliding).abs() < 1e-12
                        && (got.torsional - want.torsional).abs() < 1e-12
                );
            }
        }
    }

    #[test]
    fn straddling_frictions_are_rejected() {
        let robot = [f(1.0, 0.0, 0.0), f(1.4, 0.0, 0.0)];
        let terrain = [f(1.2, 0.0, 0.0), f(0.5, 0.0, 0.0)];
        let e = plan(&robot, &terrain).unwrap_err();
        assert!(e.contains("product rule"), "{e}");
    }
}
