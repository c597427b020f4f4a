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
fn a_venv_made_by_another_python_is_a_clear_error_naming_it_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let venv = dir.path().join(".venv");
    std::fs::create_dir_all(venv.join("bin")).unwrap();
    std::fs::write(venv.join("bin/python3"), "").unwrap();
    std::fs::write(
        venv.join("pyvenv.cfg"),
        "home = /opt/py312/bin\ninclude-system-site-packages = false\nversion = 3.12.4\nexecutable = /opt/py312/bin/python3.12\n",
    )
    .unwrap();
    let out = rat_bench()
        .args(["rollout", "--backend", "pybullet", "--rl-steps", "1"])
        .env("RAT_VENV", &venv)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "{stderr}");
    let expected = format!(
        "rat-bench: error: pybullet: found the venv {v} made by Python 3.12.4 (/opt/py312/bin/python3.12), but this build needs a venv made by CPython 3.11",
        v = venv.display()
    );
    assert!(stderr.starts_with(&expected), "{stderr}");
    let fix = format!("install it with: rm -rf {} && ", venv.display());
    assert!(
        stderr.contains(&fix) && stderr.trim_end().ends_with("scripts/setup-venv.sh"),
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
}

#[test]
fn setup_venv_refuses_a_venv_made_by_another_python_and_names_the_fix() {
    // The script copied into a fake checkout whose .venv was made by Python 3.12: it stops before
    // creating or installing anything.
    let dir = tempfile::tempdir().unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    std::fs::create_dir_all(dir.path().join("scripts")).unwrap();
    std::fs::create_dir_all(dir.path().join(".venv")).unwrap();
    std::fs::copy(
        root.join("scripts/setup-venv.sh"),
        dir.path().join("scripts/setup-venv.sh"),
    )
    .unwrap();
    let cfg = dir.path().join(".venv/pyvenv.cfg");
    std::fs::write(
        &cfg,
        "home = /opt/py312/bin\nversion = 3.12.4\nexecutable = /opt/py312/bin/python3.12\n",
    )
    .unwrap();
    let out = Command::new("bash")
        .arg(dir.path().join("scripts/setup-venv.sh"))
        .env_remove("RAT_PYTHON")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let venv = dir.path().join(".venv");
    let expected = format!(
        "setup-venv: {v} was made by Python 3.12.4 (/opt/py312/bin/python3.12), but this build needs one made by CPython 3.11 (/usr/bin/python3); recreate it: rm -rf {v} && scripts/setup-venv.sh\n",
        v = venv.canonicalize().unwrap().display()
    );
    assert_eq!(stderr, expected);
    assert_eq!(
        std::fs::read_dir(&venv).unwrap().count(),
        1,
        "nothing but pyvenv.cfg in the venv"
    );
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

/// The pids of the direct children of process `parent` (from `/proc/*/stat`).
fn children(parent: u32) -> Vec<u32> {
    let mut out = vec![];
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // The fields after the command (which may hold spaces) in parentheses: state, ppid.
        let after = &stat[stat.rfind(')').map_or(0, |i| i + 1)..];
        if after.split_whitespace().nth(1) == Some(parent.to_string().as_str()) {
            out.push(pid);
        }
    }
    out
}

#[test]
fn training_with_two_envs_runs_two_workers_and_a_killed_worker_ends_the_run_cleanly() {
    a_failed_worker_ends_the_training_cleanly(libc::SIGKILL, None, "worker process is gone");
}

#[test]
fn a_stopped_worker_ends_the_training_cleanly_after_the_reply_timeout() {
    a_failed_worker_ends_the_training_cleanly(libc::SIGSTOP, Some("2"), "gave no reply in 2.0 s");
}

#[test]
fn a_killed_worker_ends_a_transfer_cleanly_naming_the_policy_terrain_and_episode() {
    use std::io::Read;
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let no_policies = dir.path().join("policies");
    std::fs::create_dir(&no_policies).unwrap();
    let out = dir.path().join("transfer");
    let mut child = rat_bench()
        .args(["transfer", "--policies", no_policies.to_str().unwrap()])
        .args([
            "--backends",
            "pybullet",
            "--terrains",
            "flat",
            "--episodes",
            "200",
        ])
        .args(["--threads", "2", "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let workers = loop {
        let w = children(child.id());
        if w.len() == 2 {
            break w;
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "workers: {w:?}");
        assert!(child.try_wait().unwrap().is_none(), "transfer ended early");
        std::thread::sleep(Duration::from_millis(20));
    };
    // Let the workers build their scenes and run an episode or so.
    std::thread::sleep(Duration::from_secs(3));
    // SAFETY: SIGKILL to a worker process of the child this test started.
    unsafe {
        libc::kill(workers[0] as libc::pid_t, libc::SIGKILL);
    }
    let t1 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t1.elapsed() < Duration::from_secs(120),
            "the transfer hangs after its worker died"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert_eq!(status.code(), Some(5), "{stderr}");
    let line = stderr
        .lines()
        .find(|l| l.starts_with("rat-bench: error: "))
        .unwrap_or_else(|| panic!("{stderr}"));
    assert!(
        line.starts_with("rat-bench: error: trot on pybullet, terrain flat, episode with seed ")
            && line.contains("the worker process is gone (it ended with signal: 9")
            && line.contains(&format!("(worker pid {})", workers[0])),
        "{line}"
    );
    assert!(!out.join("report.md").exists(), "a report of a failed run");
}

/// Trains on PyBullet with two envs (two worker processes), sends `signal` to the second worker
/// once a checkpoint exists, and checks that the run ends within a bound with exit code 5 and an
/// error naming the environment, the episode and `needle`, leaving no worker behind.
/// `timeout_s` sets `$RAT_PYBULLET_WORKER_TIMEOUT_S`.
fn a_failed_worker_ends_the_training_cleanly(
    signal: libc::c_int,
    timeout_s: Option<&str>,
    needle: &str,
) {
    use std::io::Read;
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let ppo = std::fs::read_to_string(root.join("models/ppo.toml"))
        .unwrap()
        .replacen("n_steps = 512", "n_steps = 16", 1)
        .replacen("batch_size = 64", "batch_size = 32", 1)
        .replacen("n_epochs = 10", "n_epochs = 1", 1)
        .replacen("policy_hidden = [64, 64]", "policy_hidden = [8]", 1)
        .replacen("value_hidden = [64, 64]", "value_hidden = [8]", 1);
    let env = std::fs::read_to_string(root.join("models/env.toml"))
        .unwrap()
        .replacen("max_rl_steps = 200", "max_rl_steps = 10", 1)
        .replacen("settle_steps = 500", "settle_steps = 10", 1);
    let (p, e) = (dir.path().join("ppo.toml"), dir.path().join("env.toml"));
    std::fs::write(&p, ppo).unwrap();
    std::fs::write(&e, env).unwrap();
    let out = dir.path().join("run");
    let mut command = rat_bench();
    if let Some(t) = timeout_s {
        command.env(rat_pybullet::worker::TIMEOUT_ENV, t);
    }
    let mut child = command
        .args([
            "train",
            "--backend",
            "pybullet",
            "--terrain",
            "flat",
            "--envs",
            "2",
            "--rl-steps",
            "1000000",
            "--out",
            out.to_str().unwrap(),
            "--config",
            p.to_str().unwrap(),
            "--env",
            e.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !out.join("checkpoint.json").exists() {
        assert!(t0.elapsed() < Duration::from_secs(300), "no checkpoint");
        assert!(child.try_wait().unwrap().is_none(), "training ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    // One worker process per parallel env.
    let workers = children(child.id());
    assert_eq!(workers.len(), 2, "worker processes: {workers:?}");
    // SAFETY: a signal to a worker process of the child this test started.
    unsafe {
        libc::kill(workers[1] as libc::pid_t, signal);
    }
    let t1 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t1.elapsed() < Duration::from_secs(60),
            "the run hangs after its worker died"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert_eq!(status.code(), Some(5), "{stderr}");
    assert!(
        stderr.contains("environment ") && stderr.contains(", episode ") && stderr.contains(needle),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    // No worker outlives the run (the stopped one is killed).
    std::thread::sleep(Duration::from_millis(500));
    for w in workers {
        let stat = std::fs::read_to_string(format!("/proc/{w}/stat")).unwrap_or_default();
        assert!(
            stat.is_empty() || stat.contains(") Z"),
            "worker {w} outlived the run: {stat}"
        );
    }
}
