//! The transfer report's reading: which engine pairs transfer, which terrains break transfer,
//! the trot as an engine-only comparison, and what domain randomisation changes.

use super::metrics::{CellMetrics, randomization_pairs};
use crate::stats::mean;
use rat_core::engine::EngineId;

/// The cross-engine cells of one (source engine, target engine) pair, for trained policies on
/// their own terrain.
struct EnginePair {
    source: EngineId,
    target: EngineId,
    /// Distance retentions of the pair's cells.
    retentions: Vec<f64>,
    /// (on the source engine, on the target engine) pass rates of each policy.
    pass_rates: Vec<(f64, f64)>,
    /// (terrain, best-here retention) of each cell.
    best_here: Vec<(String, f64)>,
}

/// The report's reading: which engine pairs transfer, which terrains break transfer.
pub fn reading(cells: &[CellMetrics]) -> Vec<String> {
    let mut out = vec![];
    // Engine pairs, for trained policies on their own terrain.
    let mut pairs: Vec<EnginePair> = vec![];
    for c in cells
        .iter()
        .filter(|c| c.train_terrain.as_deref() == Some(c.terrain.as_str()))
    {
        let Some(src) = c.source_backend else {
            continue;
        };
        if src == c.target_backend {
            continue;
        }
        let own = cells
            .iter()
            .find(|o| o.policy == c.policy && o.terrain == c.terrain && o.target_backend == src);
        let entry = match pairs
            .iter()
            .position(|p| p.source == src && p.target == c.target_backend)
        {
            Some(i) => &mut pairs[i],
            None => {
                pairs.push(EnginePair {
                    source: src,
                    target: c.target_backend,
                    retentions: vec![],
                    pass_rates: vec![],
                    best_here: vec![],
                });
                pairs.last_mut().expect("just pushed")
            }
        };
        if let Some(r) = c.distance_retention {
            entry.retentions.push(r);
        }
        if let Some(o) = own {
            entry.pass_rates.push((o.pass_rate, c.pass_rate));
        }
        if let Some(b) = c.best_here_retention {
            entry.best_here.push((c.terrain.clone(), b));
        }
    }
    for EnginePair {
        source: s,
        target: t,
        retentions: ret,
        pass_rates: pass,
        best_here: best,
    } in &pairs
    {
        let r = mean(ret);
        let (ps, pt) = (
            mean(&pass.iter().map(|p| p.0).collect::<Vec<_>>()),
            mean(&pass.iter().map(|p| p.1).collect::<Vec<_>>()),
        );
        let verdict = if r >= 0.8 && pt >= 0.8 * ps {
            "transfers"
        } else if r >= 0.5 {
            "transfers partly"
        } else {
            "does not transfer"
        };
        let bound = if best.is_empty() {
            String::new()
        } else {
            // Per terrain, the mean over this pair's policies; the terrains where even the best
            // gait on the target engine stays under the aim.
            let mut capped = vec![];
            for terrain in best
                .iter()
                .map(|b| b.0.as_str())
                .collect::<std::collections::BTreeSet<_>>()
            {
                let b = mean(
                    &best
                        .iter()
                        .filter(|x| x.0 == terrain)
                        .map(|x| x.1)
                        .collect::<Vec<_>>(),
                );
                if b < 0.8 {
                    capped.push(format!("{terrain} ({:.0} %)", 100.0 * b));
                }
            }
            format!(
                " The farthest-walking gait evaluated on {t} reaches {:.0} % of the same {s} distances on average{}.",
                100.0 * mean(&best.iter().map(|b| b.1).collect::<Vec<_>>()),
                if capped.is_empty() {
                    String::new()
                } else {
                    format!(
                        "; under 80 % on {}: there no evaluated gait meets the aim, the shortfall is the engine's",
                        capped.join(", ")
                    )
                }
            )
        };
        out.push(format!(
            "{s} -> {t}: {verdict}: trained gaits keep {:.0} % of their forward distance on average (aim: 80 %), pass rate {:.2} on {s} vs {:.2} on {t}.{bound}",
            100.0 * r,
            ps,
            pt
        ));
    }
    // Terrains that break transfer: lowest mean retention over cross-engine cells.
    let mut by_terrain: Vec<(String, f64)> = vec![];
    for t in cells
        .iter()
        .map(|c| c.terrain.clone())
        .collect::<std::collections::BTreeSet<_>>()
    {
        let r: Vec<f64> = cells
            .iter()
            .filter(|c| c.terrain == t && c.source_backend.is_some_and(|s| s != c.target_backend))
            .filter_map(|c| c.distance_retention)
            .collect();
        if !r.is_empty() {
            by_terrain.push((t, mean(&r)));
        }
    }
    by_terrain.sort_by(|a, b| a.1.total_cmp(&b.1));
    if let Some((t, r)) = by_terrain.first() {
        out.push(format!(
            "Hardest terrain for transfer: {t} (cross-engine distance retention {:.0} %); easiest: {} ({:.0} %).",
            100.0 * r,
            by_terrain.last().map(|x| x.0.clone()).unwrap_or_default(),
            100.0 * by_terrain.last().map(|x| x.1).unwrap_or(f64::NAN)
        ));
    }
    // The trot as an engine-only comparison.
    for c in cells.iter().filter(|c| {
        c.policy == "trot" && c.terrain == "flat" && c.target_backend != c.reference_backend
    }) {
        if let (Some(r), Some(cv)) = (c.distance_retention, c.imu_velocity_correlation) {
            out.push(format!(
                "Open-loop trot on flat, {} vs {}: {:.0} % of the distance, IMU velocity correlation {:.2}, trajectories {:.3} m apart (RMS): the engines' contact and servo models alone, no policy feedback.",
                c.target_backend,
                c.reference_backend,
                100.0 * r,
                cv,
                c.rms_position_vs_reference_m.unwrap_or(f64::NAN)
            ));
        }
    }
    // Domain randomisation: mean cross-engine retention without and with it.
    let pairs = randomization_pairs(cells);
    if !pairs.is_empty() {
        let avg = |k: usize| {
            mean(
                &pairs
                    .iter()
                    .filter_map(|p| p.distance_retention[k])
                    .collect::<Vec<_>>(),
            )
        };
        let pass = |k: usize| {
            mean(
                &pairs
                    .iter()
                    .map(|p| p.target_pass_rate[k])
                    .collect::<Vec<_>>(),
            )
        };
        let src = |k: usize| {
            mean(
                &pairs
                    .iter()
                    .map(|p| p.source_distance_m[k])
                    .collect::<Vec<_>>(),
            )
        };
        let kept = pairs
            .iter()
            .filter(|p| p.distance_retention[1].is_some_and(|r| r >= 0.8))
            .count();
        out.push(format!(
            "Domain randomisation ({} policy/engine pairs): cross-engine distance retention {:.0} % without, {:.0} % with; pass rate on the other engines {:.2} without, {:.2} with; distance on the training engine {:.2} m without, {:.2} m with. {} of {} randomised pairs keep at least 80 % of the distance.",
            pairs.len(),
            100.0 * avg(0),
            100.0 * avg(1),
            pass(0),
            pass(1),
            src(0),
            src(1),
            kept,
            pairs.len()
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::metrics::fill_best_here;
    use crate::transfer::metrics::tests::cell;

    #[test]
    fn the_reading_names_pairs_terrains_and_randomisation() {
        use EngineId::{Mujoco, Rapier};
        let p = "ppo-mujoco-planks-s0";
        let d = "ppo-mujoco-planks-s0-dr";
        let cells = vec![
            cell(p, Mujoco, "planks", 3.0, 0.9),
            cell(p, Rapier, "planks", 1.5, 0.5),
            cell(p, Rapier, "flat", 2.0, 1.0),
            cell(d, Mujoco, "planks", 2.0, 0.8),
            cell(d, Rapier, "planks", 1.8, 0.7),
            cell("ppo-mujoco-planks-s1", Rapier, "planks", 1.0, 0.1),
        ];
        let text = reading(&cells).join("\n");
        assert!(text.contains("retention 50 % without, 90 % with"), "{text}");
        assert!(
            text.contains("Hardest terrain for transfer: planks"),
            "{text}"
        );
    }

    #[test]
    fn the_reading_bounds_a_pair_by_the_best_gait_on_the_target() {
        use EngineId::{Mujoco, Rapier};
        let p = "ppo-mujoco-planks-s0";
        let mut cells = vec![
            cell(p, Mujoco, "planks", 3.0, 0.9),
            cell(p, Rapier, "planks", 1.5, 0.5),
            cell("ppo-rapier-planks-s0", Rapier, "planks", 2.1, 0.9),
            cell("trot", Rapier, "flat", 9.0, 1.0),
            cell("trot", Mujoco, "planks", 5.0, 1.0),
        ];
        cells[2].source_backend = Some(Rapier);
        cells[2].reference_distance_m = Some(2.1);
        cells[2].distance_retention = Some(1.0);
        fill_best_here(&mut cells);
        let text = reading(&cells).join("\n");
        assert!(
            text.contains("mujoco -> rapier: transfers partly: trained gaits keep 50 %"),
            "{text}"
        );
        assert!(
            text.contains(
                "reaches 70 % of the same mujoco distances on average; under 80 % on planks (70 %): \
                 there no evaluated gait meets the aim"
            ),
            "{text}"
        );
    }
}
