//! `rat-bench replay`: the page and the recording written where it says, pure JSON on stdout with
//! `--json`, bad arguments as typed errors naming the value.

use std::process::Command;

fn rat_bench() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rat-bench"))
}

#[test]
fn replay_writes_the_page_and_the_recording_of_every_engine() {
    let dir = tempfile::tempdir().unwrap();
    let out = rat_bench()
        .args([
            "replay",
            "--terrain",
            "planks",
            "--rl-steps",
            "8",
            "--json",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let page = dir.path().join("replay.html");
    assert_eq!(v["page"].as_str().unwrap(), page.to_str().unwrap());
    assert_eq!(
        v["page_bytes"].as_u64().unwrap(),
        std::fs::metadata(&page).unwrap().len()
    );
    let rec: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("replay.json")).unwrap()).unwrap();
    assert_eq!(rec["format"], "rat-replay/1");
    assert_eq!(rec["meta"]["frame_rate_hz"], 25.0);
    let runs = v["runs"].as_array().unwrap();
    assert!(!runs.is_empty());
    assert_eq!(rec["runs"].as_array().unwrap().len(), runs.len());
    for r in runs {
        // 8 RL steps of 94 ms: 0.752 s, frames every 40 ms from 0.
        assert_eq!(r["frames"], 19, "{r}");
        assert!(r["distance_m"].as_f64().unwrap() > 0.0, "{r}");
    }
}

#[test]
fn a_bad_frame_rate_is_a_typed_error_naming_the_value() {
    let dir = tempfile::tempdir().unwrap();
    let out = rat_bench()
        .args(["replay", "--engines", "rapier", "--fps", "1000", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("frame_rate_hz") && stderr.contains("1000"),
        "{stderr}"
    );
    assert!(!dir.path().join("replay.html").exists());
}
