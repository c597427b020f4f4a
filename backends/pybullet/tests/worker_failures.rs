//! A worker process that fails (stopped, exited, killed, garbling the pipe) is a typed error after
//! a bounded time, the worker is killed, and later calls fail at once: never a hang.
use rat_core::backend::{InitialState, PhysicsBackend};
use rat_core::error::BackendError;
use rat_core::scene::CompiledScene;
use rat_pybullet::{PyBulletModel, PyBulletOptions, PyBulletWorker};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A fake worker: a shell script that drains its stdin, acknowledges `INIT` (a frame of length 0,
/// status 0), then runs `then`.
fn fake_worker(dir: &Path, name: &str, then: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(
        &path,
        format!("#!/bin/sh\ncat >/dev/null &\nprintf '\\000\\000\\000\\000\\000'\n{then}\n"),
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path
}

fn model() -> PyBulletModel {
    let scene = CompiledScene::shipped("flat").unwrap();
    PyBulletModel::compile(&scene, PyBulletOptions::default()).unwrap()
}

/// The seeded start state of seed 0 on flat ground.
fn initial(scene: &CompiledScene) -> InitialState {
    rat_core::env::Env::new(rat_pybullet::PyBulletBackend::new(scene).unwrap(), scene)
        .initial_state(0)
}

/// Whether process `pid` is gone (or a zombie nobody reaps).
fn is_gone(pid: u32) -> bool {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    stat.is_empty() || stat.contains(") Z")
}

fn engine_message(e: BackendError) -> String {
    match e {
        BackendError::Engine { message, .. } => message,
        other => panic!("not an engine error: {other:?}"),
    }
}

#[test]
fn a_silent_worker_is_killed_after_the_reply_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let exe = fake_worker(dir.path(), "silent", "exec sleep 600");
    let mut w = PyBulletWorker::spawn_model(&exe, &model()).unwrap();
    w.set_reply_timeout(Duration::from_millis(500));
    let pid = w.pid();
    let t0 = Instant::now();
    let m = engine_message(w.step().unwrap_err());
    let waited = t0.elapsed();
    assert!(
        waited >= Duration::from_millis(500) && waited < Duration::from_secs(10),
        "{waited:?}"
    );
    assert!(
        m.contains("gave no reply in 0.5 s") && m.contains(&pid.to_string()),
        "{m}"
    );
    assert!(is_gone(pid), "the silent worker {pid} was not killed");
    // Later calls fail at once with the same reason; dropping does not wait for it.
    let t1 = Instant::now();
    let again = engine_message(w.step().unwrap_err());
    assert_eq!(again, m);
    drop(w);
    assert!(t1.elapsed() < Duration::from_secs(2));
}

#[test]
fn a_worker_that_exits_or_garbles_the_pipe_is_a_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    for (name, then, needle) in [
        ("exits", "exit 3", "worker process is gone"),
        (
            "huge-frame",
            "printf '\\377\\377\\377\\377\\000'; exec sleep 600",
            "garbled the pipe",
        ),
        (
            "bad-status",
            "printf '\\000\\000\\000\\000\\007'; exec sleep 600",
            "reply status 7",
        ),
        (
            "bad-error",
            "printf '\\002\\000\\000\\000\\001\\377\\377'; exec sleep 600",
            "worker protocol",
        ),
    ] {
        let exe = fake_worker(dir.path(), name, then);
        let mut w = PyBulletWorker::spawn_model(&exe, &model()).unwrap();
        w.set_reply_timeout(Duration::from_secs(20));
        let pid = w.pid();
        let t0 = Instant::now();
        let m = engine_message(w.step().unwrap_err());
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "{name}: {:?}",
            t0.elapsed()
        );
        assert!(m.contains(needle), "{name}: {m}");
        if name == "exits" {
            assert!(
                m.contains("it ended with exit status: 3; the pipe: "),
                "{m}"
            );
        }
        assert!(is_gone(pid), "{name}: worker {pid} still runs");
        assert_eq!(engine_message(w.step().unwrap_err()), m, "{name}");
    }
}

#[test]
fn a_stopped_real_worker_is_killed_after_the_reply_timeout() {
    let scene = CompiledScene::shipped("flat").unwrap();
    let mut w = PyBulletWorker::spawn(
        Path::new(env!("CARGO_BIN_EXE_rat-pybullet-worker")),
        &scene,
        PyBulletOptions::default(),
    )
    .unwrap();
    w.reset(&initial(&scene)).unwrap();
    w.step().unwrap();
    w.set_reply_timeout(Duration::from_secs(1));
    let pid = w.pid();
    // SAFETY: SIGSTOP to the worker process this test started.
    assert_eq!(unsafe { libc::kill(pid as libc::pid_t, libc::SIGSTOP) }, 0);
    let t0 = Instant::now();
    let m = engine_message(w.step().unwrap_err());
    assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
    assert!(m.contains("gave no reply in 1.0 s"), "{m}");
    assert!(is_gone(pid), "the stopped worker {pid} was not killed");
}
