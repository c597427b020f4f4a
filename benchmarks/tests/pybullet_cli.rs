//! The real `rat-bench` binary with the PyBullet backend: `--json` stdout is pure JSON although
//! pybullet prints to C stdout, and a missing Python venv is a clean error.
#![cfg(feature = "pybullet")]

use std::process::Command;

fn rat_bench() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rat-bench"))
}

#[test]
fn rollout_json_stdout_is_pure_json() {
    let out = rat_bench()
        .args([
            "rollout",
            "--backend",
            "pybullet",
            "--terrain",
            "planks",
            "--policy",
            "trot",
            "--rl-steps",
            "3",
            "--json",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8(out.stdout).unwrap();
    let v: serde_json::Value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}):\n{stdout}"));
    assert_eq!(v["backend"], "pybullet");
    assert_eq!(v["terrain"], "planks");
    assert_eq!(v["rl_steps"], 3);
    assert!(v["distance_m"].as_f64().unwrap().is_finite());
    // pybullet's import banner went to stderr, not into the JSON.
    assert!(stderr.contains("pybullet build time"), "{stderr}");
    assert!(!stdout.contains("build time"));
}

#[test]
fn bench_step_json_has_the_rates() {
    let out = rat_bench()
        .args([
            "bench-step",
            "--backend",
            "pybullet",
            "--terrain",
            "flat",
            "--steps",
            "940",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for k in [
        "raw_steps_per_second",
        "env_steps_per_second",
        "overhead_ratio",
    ] {
        assert!(v[k].as_f64().unwrap() > 0.0, "{k}: {v}");
    }
}

#[test]
fn missing_venv_is_a_clean_error_naming_the_setup_script() {
    let out = rat_bench()
        .args([
            "rollout",
            "--backend",
            "pybullet",
            "--terrain",
            "flat",
            "--rl-steps",
            "1",
            "--json",
        ])
        .env("RAT_VENV", "/nonexistent/venv")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "{stderr}");
    assert!(stderr.contains("scripts/setup-venv.sh"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(out.stdout.is_empty());
}

#[test]
fn rat_bench_hosts_pybullet_workers() {
    use rat_core::env::Env;
    use rat_core::rollout::rollout;
    use rat_core::scene::CompiledScene;
    use rat_core::spec::{EnvSpec, Scene};
    use rat_policies::OpenLoopTrot;
    use rat_pybullet::{PyBulletBackend, PyBulletOptions, PyBulletWorker};
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = 5;
    let scene = CompiledScene::new(Scene::shipped("logs").unwrap(), spec).unwrap();
    let worker = PyBulletWorker::spawn(
        std::path::Path::new(env!("CARGO_BIN_EXE_rat-bench")),
        &scene,
        PyBulletOptions::default(),
    )
    .unwrap();
    let mut a = Env::new(worker, &scene);
    let mut b = Env::new(PyBulletBackend::new(&scene).unwrap(), &scene);
    let ra = rollout(&mut a, &mut OpenLoopTrot::default(), 0, None).unwrap();
    let rb = rollout(&mut b, &mut OpenLoopTrot::default(), 0, None).unwrap();
    assert_eq!(ra.trajectory, rb.trajectory);
    assert_eq!(ra.rl_steps, 5);
}
