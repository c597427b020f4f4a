//! `rat-bench attribute` end to end on Rapier: a target robot file that differs from the source
//! in the timestep and the foot friction, with the sweep; the files it writes.

use std::path::Path;
use std::process::Command;

#[test]
fn attribute_writes_its_report_and_the_shares_sum_to_the_gap() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root.join("models/robot/rat.toml")).unwrap();
    let edited = text.replacen("timestep_s = 0.002", "timestep_s = 0.004", 1);
    assert_ne!(edited, text, "the shipped robot sets timestep_s = 0.002");
    let robot = dir.path().join("coarse.toml");
    std::fs::write(&robot, edited).unwrap();
    let out = dir.path().join("attr");
    let o = Command::new(env!("CARGO_BIN_EXE_rat-bench"))
        .current_dir(&root)
        .args([
            "attribute",
            "--policy",
            "trot",
            "--from",
            "rapier",
            "--to",
            "rapier",
            "--terrain",
            "flat",
            "--episodes",
            "2",
            "--rl-steps",
            "12",
            "--factors",
            "engine,timestep",
            "--to-robot",
            robot.to_str().unwrap(),
            "--sweep",
            "--scales",
            "1.25",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("attribution.json")).unwrap())
            .unwrap();
    assert_eq!(report, file);
    let a = &report["attribution"];
    let gap = a["gap"]["distance_m"]["mean"].as_f64().unwrap();
    assert!(gap.abs() > 1e-4, "{gap}");
    let shares = a["shares"].as_array().unwrap();
    assert_eq!(shares[0]["factor"], "engine");
    assert_eq!(shares[0]["distance_m"]["mean"].as_f64(), Some(0.0));
    assert!((shares[1]["distance_m"]["mean"].as_f64().unwrap() - gap).abs() < 1e-12);
    // Five knobs at one scale each.
    assert_eq!(report["sweep"].as_array().unwrap().len(), 5);
    let md = std::fs::read_to_string(out.join("attribution.md")).unwrap();
    assert!(
        md.contains("| timestep |") && md.contains("## Sensitivity"),
        "{md}"
    );
    let svg = std::fs::read_to_string(out.join("waterfall.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    // Source, two factors, target: four bars.
    assert_eq!(svg.matches("<rect x=").count(), 4, "{svg}");
}
