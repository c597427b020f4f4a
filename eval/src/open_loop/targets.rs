//! Issue 11's targets for the faithful twin's open-loop figures against the authors' model, as
//! one check every engine's tests call: flat speed within 10 % of 0.157 m/s, the hind and front
//! foot points' 95th-percentile heights within 2 mm of 7.2 and 21.1 mm, the IMU height while
//! trotting (mean, p5, p95) and standing within 3 mm of the authors'.

use super::OpenLoopSummary;
use super::reference::RefSummary;

/// The authors' flat speed the target is relative to (m/s): their 2.95 m over 18.8 s.
pub const FLAT_SPEED_MPS: f64 = 0.157;
/// Allowed relative speed error.
pub const SPEED_TOLERANCE: f64 = 0.10;
/// The authors' hind and front foot heights, 95th percentile (m).
pub const FOOT_P95_M: (f64, f64) = (0.0072, 0.0211);
/// Allowed foot height error (m).
pub const FOOT_TOLERANCE_M: f64 = 0.002;
/// Allowed IMU height error (m).
pub const IMU_TOLERANCE_M: f64 = 0.003;

/// The flat targets `s` misses against the authors' flat summary `r`, one line each (empty: all
/// met). Every start must also have passed.
pub fn flat_misses(s: &OpenLoopSummary, r: &RefSummary) -> Vec<String> {
    let mut out = vec![];
    if s.passed != s.starts {
        out.push(format!("passed {} of {} starts", s.passed, s.starts));
    }
    if (s.speed_mean_mps / FLAT_SPEED_MPS - 1.0).abs() >= SPEED_TOLERANCE {
        out.push(format!(
            "speed {:.4} m/s, target {FLAT_SPEED_MPS} m/s +- {:.0} %",
            s.speed_mean_mps,
            100.0 * SPEED_TOLERANCE
        ));
    }
    if (s.imu_stand_mean_m - r.imu_height_stand_m_mean).abs() >= IMU_TOLERANCE_M {
        out.push(format!(
            "IMU standing {:.5} m, authors {:.5} m",
            s.imu_stand_mean_m, r.imu_height_stand_m_mean
        ));
    }
    let (Some(p), Some(f)) = (s.posture, r.flat_figures) else {
        out.push("no posture figures".into());
        return out;
    };
    for (name, got, want) in [
        ("hind", p.hind_foot_height_m.p95, FOOT_P95_M.0),
        ("front", p.front_foot_height_m.p95, FOOT_P95_M.1),
    ] {
        if (got - want).abs() >= FOOT_TOLERANCE_M {
            out.push(format!(
                "{name} foot p95 {got:.5} m, target {want} m +- {FOOT_TOLERANCE_M} m"
            ));
        }
    }
    let want = f.imu_height_trot_m;
    for (key, got, want) in [
        ("mean", p.imu_height_m.mean, want.mean),
        ("p5", p.imu_height_m.p5, want.p5),
        ("p95", p.imu_height_m.p95, want.p95),
    ] {
        if (got - want).abs() >= IMU_TOLERANCE_M {
            out.push(format!("IMU trot {key} {got:.5} m, authors {want:.5} m"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::open_loop::AuthorsReference;
    use crate::posture::{MeanSpread, PostureFigures, Spread};

    fn summary_like_the_authors(r: &RefSummary) -> OpenLoopSummary {
        let f = r.flat_figures.unwrap();
        let spread = |s: crate::open_loop::reference::RefSpread| Spread {
            p5: s.p5,
            p50: s.p50.unwrap_or(s.p5),
            p95: s.p95,
        };
        OpenLoopSummary {
            terrain: "flat".into(),
            starts: 3,
            passed: 3,
            stuck: 0,
            fallen: 0,
            distance_mean_m: r.distance_m.mean,
            distance_min_m: r.distance_m.min,
            distance_max_m: r.distance_m.max,
            speed_mean_mps: r.speed_mps_mean,
            imu_stand_mean_m: r.imu_height_stand_m_mean,
            posture: Some(PostureFigures {
                samples: 100,
                front_foot_height_m: spread(f.front_foot_height_m),
                hind_foot_height_m: spread(f.hind_foot_height_m),
                imu_height_m: MeanSpread {
                    mean: f.imu_height_trot_m.mean,
                    p5: f.imu_height_trot_m.p5,
                    p95: f.imu_height_trot_m.p95,
                },
                pitch_rad: spread(f.pitch_rad),
                roll_rad: spread(f.roll_rad),
                front_tendon_at_limit: Some(f.front_tendon_at_limit_fraction),
                hind_tendon_at_limit: Some(f.hind_tendon_at_limit_fraction),
            }),
        }
    }

    #[test]
    fn the_authors_own_figures_meet_the_targets_and_each_miss_is_named() {
        let r = *AuthorsReference::shipped()
            .unwrap()
            .terrain("flat")
            .unwrap();
        let s = summary_like_the_authors(&r);
        assert_eq!(flat_misses(&s, &r), Vec::<String>::new());
        let mut slow = s.clone();
        slow.speed_mean_mps = 0.14;
        slow.passed = 2;
        let m = flat_misses(&slow, &r);
        assert_eq!(m.len(), 2, "{m:?}");
        assert!(m[0].contains("passed 2 of 3") && m[1].contains("speed 0.1400"));
        let mut high = s.clone();
        let p = high.posture.as_mut().unwrap();
        p.hind_foot_height_m.p95 = 0.0093; // 2.1 mm over 7.2 mm
        p.imu_height_m.p5 -= 0.0031;
        let m = flat_misses(&high, &r);
        assert_eq!(m.len(), 2, "{m:?}");
        assert!(m[0].starts_with("hind foot p95") && m[1].starts_with("IMU trot p5"));
    }
}
