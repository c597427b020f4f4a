//! Bad inputs to the `rat-bench` binary, as a careless or hostile user gives them (issue 15):
//! every case must end in a typed error whose message names the file, the field, the value and
//! the allowed range, with the exit code of its class (`rat-bench --help`), or in a documented
//! outcome. No case may panic, hang (each runs under a time limit) or exit 0 with garbage.
//!
//! The cases run on Rapier and stop before any long simulation, so the whole suite takes
//! seconds; the training cases (SIGTERM, lock, resume) use a tiny network and short episodes.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_rat-bench");

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The outcome of one run of the binary.
struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

/// Runs the binary with `args` in `cwd`, stdout to `stdout` (a pipe when `None`), killing it
/// after `limit` (a hang is a failure of the case).
fn run_in(args: &[String], cwd: &Path, stdout: Option<std::fs::File>, limit: Duration) -> Run {
    let mut cmd = Command::new(BIN);
    cmd.args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stderr(Stdio::piped());
    match stdout {
        Some(f) => cmd.stdout(f),
        None => cmd.stdout(Stdio::piped()),
    };
    let mut child = cmd.spawn().expect("rat-bench starts");
    let mut out_pipe = child.stdout.take();
    let mut err_pipe = child.stderr.take().unwrap();
    let out_thread = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(p) = out_pipe.as_mut() {
            let _ = p.read_to_string(&mut s);
        }
        s
    });
    let err_thread = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err_pipe.read_to_string(&mut s);
        s
    });
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    Run {
        code: status.and_then(|s| s.code()),
        stdout: out_thread.join().unwrap(),
        stderr: err_thread.join().unwrap(),
    }
}

/// One bad input and what it must give.
struct Case {
    name: String,
    args: Vec<String>,
    code: i32,
    /// Substrings the error message (stderr) must contain: file, field, value, range.
    needles: Vec<String>,
}

fn case(name: &str, args: &[&str], code: i32, needles: &[&str]) -> Case {
    Case {
        name: name.into(),
        args: args.iter().map(|s| s.to_string()).collect(),
        code,
        needles: needles.iter().map(|s| s.to_string()).collect(),
    }
}

/// Checks one run against its case; `Err` with a description of what is wrong.
fn check(c: &Case, r: &Run) -> Result<(), String> {
    let Some(code) = r.code else {
        return Err(format!("{}: hung or was killed by a signal", c.name));
    };
    if r.stderr.contains("panicked") || code == 101 {
        return Err(format!("{}: panicked: {}", c.name, r.stderr));
    }
    if code != c.code {
        return Err(format!(
            "{}: exit code {code}, expected {}; stderr: {}",
            c.name, c.code, r.stderr
        ));
    }
    for n in &c.needles {
        if !r.stderr.contains(n.as_str()) {
            return Err(format!(
                "{}: the message does not name `{n}`: {}",
                c.name, r.stderr
            ));
        }
    }
    Ok(())
}

/// Writes `text` with `from` replaced by `to` (which must occur) into `dir/name`.
fn variant(dir: &Path, name: &str, text: &str, from: &str, to: &str) -> String {
    assert!(
        text.contains(from),
        "`{from}` is not in the file for {name}"
    );
    let p = dir.join(name);
    std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
    p.to_str().unwrap().to_string()
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    c ^ 0xFFFF_FFFF
}

/// The body of a policy or checkpoint file, as JSON.
fn body_of(path: &Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap();
    let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
    let body = bytes[nl + 1..].strip_suffix(b"\n}\n").unwrap();
    serde_json::from_slice(body).unwrap()
}

/// Writes `body` as a well-formed file of format `format` (right checksum and length), so that
/// only the content can be wrong.
fn write_file_of(path: &Path, format: &str, body: &serde_json::Value) {
    let body = serde_json::to_vec_pretty(body).unwrap();
    let mut out = format!(
        "{{\"format\":\"{format}\",\"version\":1,\"crc32\":\"{:08x}\",\"body_bytes\":{},\"body\":\n",
        crc32(&body),
        body.len()
    )
    .into_bytes();
    out.extend_from_slice(&body);
    out.extend_from_slice(b"\n}\n");
    std::fs::write(path, out).unwrap();
}

/// A policy file derived from the shipped Rapier flat policy by `edit`.
fn policy_variant(dir: &Path, name: &str, edit: impl Fn(&mut serde_json::Value)) -> String {
    let mut body = body_of(&root().join("models/policies/rapier-flat/policy.json"));
    edit(&mut body);
    let p = dir.join(name);
    write_file_of(&p, "rat-ppo-policy", &body);
    p.to_str().unwrap().to_string()
}

#[test]
fn every_bad_input_ends_in_a_clear_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let env = std::fs::read_to_string(root().join("models/env.toml")).unwrap();
    let robot = std::fs::read_to_string(root().join("models/robot/rat.toml")).unwrap();
    let planks = std::fs::read_to_string(root().join("models/terrains/planks.toml")).unwrap();
    let ppo = std::fs::read_to_string(root().join("models/ppo.toml")).unwrap();
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let mut cases = vec![];

    // Env specs (`--env`), each naming the file, the field, the value and the range.
    for (name, from, to, needles) in [
        (
            "n_div.toml",
            "n_div = 8",
            "n_div = 4000000000",
            &["n_div.toml", "gait.n_div", "4000000000", "[1, 64]"][..],
        ),
        (
            "n_div0.toml",
            "n_div = 8",
            "n_div = 0",
            &["n_div0.toml", "gait.n_div", "0"],
        ),
        (
            "settle.toml",
            "settle_steps = 500",
            "settle_steps = 4000000000",
            &[
                "settle.toml",
                "episode.settle_steps",
                "4000000000",
                "[0, 100000]",
            ],
        ),
        (
            "kvel.toml",
            "k_vel = 4.0",
            "k_vel = 1e308",
            &["kvel.toml", "reward.k_vel", "[-1000000, 1000000]"],
        ),
        (
            "freq.toml",
            "frequency_hz = 0.67",
            "frequency_hz = 1e-9",
            &["freq.toml", "gait.timing.frequency_hz", "[0.05, 20] Hz"],
        ),
        (
            "curve.toml",
            "half_length_m = 0.03",
            "half_length_m = nan",
            &["curve.toml", "curves.front.half_length_m", "NaN"],
        ),
        (
            "maxrl.toml",
            "max_rl_steps = 200",
            "max_rl_steps = 4294967295",
            &["maxrl.toml", "episode.max_rl_steps", "[1, 100000]"],
        ),
        (
            "noise.toml",
            "yaw_rad = 0.0",
            "yaw_rad = 1e300",
            &["noise.toml", "episode.init_noise.yaw_rad"],
        ),
        (
            "latency.toml",
            "latency_steps = 0",
            "latency_steps = 100000",
            &["latency.toml", "episode.imu.latency_steps", "64"],
        ),
        (
            "unknown_field.toml",
            "k_vel = 4.0",
            "k_vel = 4.0\nk_vell = 1.0",
            &["unknown_field.toml", "k_vell"],
        ),
        (
            "negative_u32.toml",
            "n_div = 8",
            "n_div = -8",
            &["negative_u32.toml", "n_div"],
        ),
    ] {
        let f = variant(d, name, &env, from, to);
        let mut c = case(
            &format!("--env {name}"),
            &["rollout", "--env", &f],
            3,
            needles,
        );
        c.needles.push(f.clone());
        cases.push(c);
    }
    std::fs::write(d.join("empty.toml"), "").unwrap();
    std::fs::write(d.join("garbage.toml"), [0xff, 0xfe, 0x00, 0x41, 0x5b]).unwrap();
    std::fs::write(
        d.join("huge.toml"),
        vec![b'#'; (rat_core::limits::MAX_SPEC_FILE_BYTES + 1) as usize],
    )
    .unwrap();
    for (name, needles) in [
        ("empty.toml", &["empty.toml", "malformed env spec"][..]),
        ("garbage.toml", &["garbage.toml"]),
        ("huge.toml", &["huge.toml", "16777216 bytes"]),
        ("missing.toml", &["missing.toml", "No such file"]),
    ] {
        let f = d.join(name);
        cases.push(case(
            &format!("--env {name}"),
            &["rollout", "--env", f.to_str().unwrap()],
            3,
            needles,
        ));
    }
    cases.push(case(
        "--env DIR",
        &["rollout", "--env", d.to_str().unwrap()],
        3,
        &["cannot read spec file"],
    ));

    // Robot specs (`--robot`).
    for (name, from, to, needles) in [
        (
            "timestep.toml",
            "timestep_s = 0.002",
            "timestep_s = 1e-9",
            &[
                "timestep.toml",
                "simulation.timestep_s",
                "[0.00001, 0.05] s",
            ][..],
        ),
        (
            "mass.toml",
            "mass_kg = 0.15",
            "mass_kg = 1e300",
            &["mass.toml", "trunk.parts[0].mass_kg", "[0.00001, 100] kg"],
        ),
        (
            "torque.toml",
            "torque_limit_nm = 0.4",
            "torque_limit_nm = -1.0",
            &["torque.toml", "servo.torque_limit_nm", "-1"],
        ),
        (
            "kp.toml",
            "kp_nm_per_rad = 300.0",
            "kp_nm_per_rad = 1e300",
            &["kp.toml", "legs.front.kp_nm_per_rad"],
        ),
    ] {
        let f = variant(d, name, &robot, from, to);
        cases.push(case(
            &format!("--robot {name}"),
            &["rollout", "--robot", &f],
            3,
            needles,
        ));
    }

    // Terrain files (`--terrain FILE`) and names.
    for (name, from, to, needles) in [
        (
            "friction0.toml",
            "sliding = 1.0",
            "sliding = 0.0",
            &["friction0.toml", "friction.sliding", "0"][..],
        ),
        (
            "far.toml",
            "position_m = [0.3, 0.0, 0.0]",
            "position_m = [1e300, 0.0, 0.0]",
            &[
                "far.toml",
                "obstacles[0].position_m[0]",
                "[-10000, 10000] m",
            ],
        ),
    ] {
        let f = variant(d, name, &planks, from, to);
        cases.push(case(
            &format!("--terrain {name}"),
            &["rollout", "--terrain", &f],
            3,
            needles,
        ));
    }
    cases.push(case(
        "--terrain moon",
        &["rollout", "--terrain", "moon"],
        3,
        &["unknown terrain `moon`", "planks"],
    ));

    // PPO configurations (`train --config`): rejected before any work.
    let train = |config: &str| -> Vec<String> {
        [
            "train",
            "--backend",
            "rapier",
            "--terrain",
            "flat",
            "--rl-steps",
            "64",
            "--out",
            o,
            "--config",
            config,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    for (name, from, to, needles) in [
        (
            "n_steps.toml",
            "n_steps = 512",
            "n_steps = 100000000000",
            &["n_steps.toml", "`n_steps`", "100000000000", "[1, 16384]"][..],
        ),
        (
            "n_epochs.toml",
            "n_epochs = 10",
            "n_epochs = 1000000",
            &["n_epochs.toml", "`n_epochs`", "1000000", "[1, 100]"],
        ),
        (
            "network.toml",
            "policy_hidden = [64, 64]",
            "policy_hidden = [4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096]",
            &["network.toml", "network.policy_hidden", "512 units"],
        ),
        (
            "clip.toml",
            "clip = 10.0",
            "clip = -1.0",
            &["clip.toml", "obs_norm.clip", "-1"],
        ),
        (
            "lr.toml",
            "learning_rate = 3e-4",
            "learning_rate = nan",
            &["lr.toml", "learning_rate", "NaN"],
        ),
        (
            "negative.toml",
            "n_steps = 512",
            "n_steps = -1",
            &["negative.toml", "malformed PPO config", "n_steps"],
        ),
    ] {
        let f = variant(d, name, &ppo, from, to);
        let mut c = case(&format!("--config {name}"), &[], 3, needles);
        c.args = train(&f);
        cases.push(c);
    }

    // Randomisation ranges (`train --randomization`), checked against the specs up front.
    for (name, text, needles) in [
        (
            "friction_scale0.toml",
            "friction_scale = { low = 0.0, high = 1.0 }",
            &[
                "friction_scale0.toml",
                "randomization.friction_scale.low",
                "[0.01, 100]",
            ][..],
        ),
        (
            "mass_scale.toml",
            "mass_scale = { low = 0.001, high = 1.0 }",
            &["mass_scale.toml", "randomization.mass_scale.low", "0.001"],
        ),
        (
            "huge_range.toml",
            "kp_scale = { low = 1.0, high = 1e300 }",
            &["huge_range.toml", "randomization.kp_scale.high"],
        ),
        (
            "empty_range.toml",
            "torque_limit_scale = { low = 1.2, high = 0.8 }",
            &["empty_range.toml", "randomization.torque_limit_scale"],
        ),
        (
            "typo.toml",
            "mass_scal = { low = 0.9, high = 1.1 }",
            &["typo.toml", "mass_scal"],
        ),
    ] {
        let f = d.join(name);
        std::fs::write(&f, text).unwrap();
        let mut args = train(&variant(d, "ok-ppo.toml", &ppo, "n_steps", "n_steps"));
        args.extend(["--randomization".into(), f.to_str().unwrap().into()]);
        let code = if name == "typo.toml" { 2 } else { 3 };
        let mut c = case(&format!("--randomization {name}"), &[], code, needles);
        c.args = args;
        cases.push(c);
    }

    // Command-line values.
    for (name, args, code, needles) in [
        (
            "train --rl-steps 4294967295",
            &[
                "train",
                "--backend",
                "rapier",
                "--terrain",
                "flat",
                "--rl-steps",
                "4294967295",
                "--out",
                o,
            ][..],
            2,
            &["--rl-steps", "4294967295", "[1, 1000000000]"][..],
        ),
        (
            "train --rl-steps 0",
            &[
                "train",
                "--backend",
                "rapier",
                "--terrain",
                "flat",
                "--rl-steps",
                "0",
                "--out",
                o,
            ],
            2,
            &["--rl-steps", "[1, 1000000000]"],
        ),
        (
            "train --envs 0",
            &[
                "train",
                "--backend",
                "rapier",
                "--terrain",
                "flat",
                "--rl-steps",
                "64",
                "--envs",
                "0",
                "--out",
                o,
            ],
            2,
            &["--envs", "[1, 64]"],
        ),
        (
            "train --envs 100000",
            &[
                "train",
                "--backend",
                "rapier",
                "--terrain",
                "flat",
                "--rl-steps",
                "64",
                "--envs",
                "100000",
                "--out",
                o,
            ],
            2,
            &["--envs", "100000"],
        ),
        (
            "rollout --rl-steps 0",
            &["rollout", "--rl-steps", "0"],
            2,
            &["--rl-steps", "0", "[1, 100000]"],
        ),
        (
            "rollout --rl-steps 4294967296",
            &["rollout", "--rl-steps", "4294967296"],
            2,
            &["--rl-steps", "4294967296"],
        ),
        (
            "transfer --episodes 0",
            &[
                "transfer",
                "--backends",
                "rapier",
                "--terrains",
                "flat",
                "--episodes",
                "0",
                "--out",
                o,
            ],
            2,
            &["--episodes", "[1, 10000]"],
        ),
        (
            "report --episodes 0",
            &[
                "report",
                "--backends",
                "rapier",
                "--terrains",
                "flat",
                "--episodes",
                "0",
                "--out",
                o,
            ],
            2,
            &["--episodes", "[1, 10000]"],
        ),
        (
            "transfer --backends rapier,rapier",
            &[
                "transfer",
                "--backends",
                "rapier,rapier",
                "--terrains",
                "flat",
                "--out",
                o,
            ],
            2,
            &["rapier"],
        ),
        (
            "evaluate --threads 0",
            &["evaluate", "--terrain", "flat", "--threads", "0", "trot"],
            2,
            &["--threads", "[1, 256]"],
        ),
        (
            "bench-step --steps 0",
            &["bench-step", "--steps", "0"],
            2,
            &["--steps", "[1, 10000000]"],
        ),
        (
            "rollout --backend bullet",
            &["rollout", "--backend", "bullet"],
            2,
            &["bullet"],
        ),
        ("unknown command", &["fly"], 2, &["fly"]),
        (
            "rollout --seed -1",
            &["rollout", "--seed", "-1"],
            2,
            &["unexpected argument '-1'"],
        ),
    ] {
        cases.push(case(name, args, code, needles));
    }

    // Policy files (`rollout --policy`): the env spec, the normaliser and the network checked.
    let policies: Vec<(&str, String, i32, Vec<&str>)> = vec![
        (
            "policy with obs_norm clip -1",
            policy_variant(d, "clip.json", |b| {
                b["policy"]["normalizer"]["config"]["clip"] = (-1.0).into()
            }),
            3,
            vec!["clip.json", "policy.normalizer.config.clip", "-1"],
        ),
        (
            "policy with gait.n_div 4e9",
            policy_variant(d, "ndiv.json", |b| {
                b["env_spec"]["gait"]["n_div"] = 4_000_000_000u64.into()
            }),
            3,
            vec!["ndiv.json", "env_spec.gait.n_div", "4000000000", "[1, 64]"],
        ),
        (
            "policy with settle_steps 4e9",
            policy_variant(d, "settle.json", |b| {
                b["env_spec"]["episode"]["settle_steps"] = 4_000_000_000u64.into()
            }),
            3,
            vec!["settle.json", "env_spec.episode.settle_steps"],
        ),
        (
            "policy with k_vel 1e308",
            policy_variant(d, "kvel.json", |b| {
                b["env_spec"]["reward"]["k_vel"] = 1e308.into()
            }),
            3,
            vec!["kvel.json", "env_spec.reward.k_vel"],
        ),
        (
            "policy with a negative variance",
            policy_variant(d, "var.json", |b| {
                b["policy"]["normalizer"]["var"][2] = (-1.0).into()
            }),
            3,
            vec!["var.json", "normalizer", "non-negative"],
        ),
        (
            "policy with a 16 x 4096 network",
            policy_variant(d, "net.json", |b| {
                b["policy"]["network"]["policy_hidden"] = serde_json::Value::from(vec![4096; 16])
            }),
            3,
            vec!["net.json", "policy.network.policy_hidden", "512 units"],
        ),
        (
            "policy trained with n_epochs 1e6",
            policy_variant(d, "epochs.json", |b| {
                b["trained"]["config"]["n_epochs"] = 1_000_000.into()
            }),
            3,
            vec!["epochs.json", "trained.config.n_epochs", "[1, 100]"],
        ),
        (
            "policy with a null mean (NaN in JSON)",
            policy_variant(d, "nan.json", |b| {
                b["policy"]["normalizer"]["mean"][0] = serde_json::Value::Null
            }),
            3,
            vec!["nan.json", "body"],
        ),
    ];
    for (name, file, code, needles) in policies {
        cases.push(case(name, &["rollout", "--policy", &file], code, &needles));
    }
    std::fs::write(d.join("empty.json"), "").unwrap();
    std::fs::write(
        d.join("header.json"),
        "{\"format\":\"rat-ppo-policy\",\"version\":1,\"crc32\":\"00",
    )
    .unwrap();
    let ck_as_policy = d.join("checkpoint-as-policy.json");
    write_file_of(
        &ck_as_policy,
        "rat-ppo-checkpoint",
        &serde_json::json!({"x": 1}),
    );
    for (name, file, code, needles) in [
        (
            "empty policy file",
            d.join("empty.json"),
            3,
            &["empty.json", "is empty (0 bytes)"][..],
        ),
        (
            "policy header cut off",
            d.join("header.json"),
            3,
            &["header.json", "cut off"],
        ),
        (
            "missing policy file",
            d.join("nosuch.json"),
            3,
            &["nosuch.json", "No such file"],
        ),
        (
            "policy directory",
            d.to_path_buf(),
            2,
            &["--policy", "is a directory"],
        ),
        (
            "checkpoint given as policy",
            ck_as_policy.clone(),
            3,
            &["rat-ppo-checkpoint", "expected `rat-ppo-policy`"],
        ),
    ] {
        cases.push(case(
            name,
            &["rollout", "--policy", file.to_str().unwrap()],
            code,
            needles,
        ));
    }
    cases.push(case(
        "evaluate a missing policy",
        &[
            "evaluate",
            "--backend",
            "rapier",
            "--terrain",
            "flat",
            "nosuch",
        ],
        3,
        &["policy `nosuch` not found", "no file or directory"],
    ));
    cases.push(case(
        "evaluate a directory that is not a run",
        &[
            "evaluate",
            "--backend",
            "rapier",
            "--terrain",
            "flat",
            d.to_str().unwrap(),
        ],
        3,
        &["is a directory but not a training run"],
    ));

    // The open-loop table.
    let bad_ref = d.join("reference.json");
    std::fs::write(&bad_ref, br#"{"runs": []}"#).unwrap();
    for (name, args, code, needles) in [
        (
            "open-loop --starts 0",
            vec!["open-loop", "--backends", "rapier", "--starts", "0"],
            2,
            vec!["--starts", "0 is outside the allowed range [1, 1000]"],
        ),
        (
            "open-loop an unknown twin",
            vec!["open-loop", "--backends", "rapier", "--twins", "stiff"],
            2,
            vec!["--twins", "unknown twin `stiff`", "faithful and rigid"],
        ),
        (
            "open-loop a twin listed twice",
            vec![
                "open-loop",
                "--backends",
                "rapier",
                "--twins",
                "rigid,rigid",
            ],
            2,
            vec!["--twins", "listed twice"],
        ),
        (
            "open-loop a terrain listed twice",
            vec![
                "open-loop",
                "--backends",
                "rapier",
                "--terrains",
                "flat,flat",
            ],
            2,
            vec!["--terrains", "listed twice"],
        ),
        (
            "open-loop a reference without the published run",
            vec![
                "open-loop",
                "--backends",
                "rapier",
                "--reference",
                bad_ref.to_str().unwrap(),
            ],
            3,
            vec![
                "reference.json",
                "no run of the published model under MuJoCo 3.17.0",
            ],
        ),
    ] {
        cases.push(case(name, &args, code, &needles));
    }

    // The gap attribution.
    let attr = |extra: &[&'static str]| {
        let mut v = vec![
            "attribute",
            "--policy",
            "trot",
            "--from",
            "rapier",
            "--to",
            "rapier",
            "--terrain",
            "flat",
        ];
        v.extend_from_slice(extra);
        v
    };
    for (name, args, code, needles) in [
        (
            "attribute an unknown factor",
            attr(&["--factors", "solver"]),
            2,
            vec![
                "--factors",
                "unknown factor `solver`",
                "engine, timestep, contact",
            ],
        ),
        (
            "attribute a factor listed twice",
            attr(&["--factors", "engine,engine"]),
            2,
            vec!["--factors", "listed twice"],
        ),
        (
            "attribute a sweep scale of 0",
            attr(&["--sweep", "--scales", "0"]),
            2,
            vec!["--scales", "0 is outside [0.1, 10]"],
        ),
        (
            "attribute a sweep scale that is not a number",
            attr(&["--scales", "nan,x"]),
            2,
            vec!["--scales"],
        ),
        (
            "attribute --episodes 0",
            attr(&["--episodes", "0"]),
            2,
            vec!["--episodes", "0 is outside the allowed range"],
        ),
        (
            "attribute two equal configurations",
            attr(&["--episodes", "1", "--rl-steps", "2"]),
            2,
            vec!["nothing to attribute"],
        ),
        (
            "attribute an unknown engine",
            vec![
                "attribute",
                "--policy",
                "trot",
                "--from",
                "rapier",
                "--to",
                "ode",
                "--terrain",
                "flat",
            ],
            2,
            vec!["ode"],
        ),
    ] {
        cases.push(case(name, &args, code, &needles));
    }

    // Outputs.
    let file = d.join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let under_file = file.join("out");
    cases.push(case(
        "train --out under a regular file",
        &[
            "train",
            "--backend",
            "rapier",
            "--terrain",
            "flat",
            "--rl-steps",
            "64",
            "--out",
            under_file.to_str().unwrap(),
        ],
        6,
        &["--out", "not writable"],
    ));
    let locked = d.join("locked");
    std::fs::create_dir_all(&locked).unwrap();
    // Process 1 is always alive: the lock is held.
    std::fs::write(locked.join(".rat-bench.lock"), "1\n").unwrap();
    cases.push(case(
        "train --out locked by a live process",
        &[
            "train",
            "--backend",
            "rapier",
            "--terrain",
            "flat",
            "--rl-steps",
            "64",
            "--out",
            locked.to_str().unwrap(),
        ],
        6,
        &["in use by rat-bench process 1", ".rat-bench.lock"],
    ));

    let mut failures = vec![];
    let n = cases.len();
    for c in &cases {
        let r = run_in(&c.args, d, None, Duration::from_secs(60));
        if let Err(e) = check(c, &r) {
            failures.push(e);
        } else if !r.stdout.is_empty() {
            failures.push(format!("{}: printed on stdout: {}", c.name, r.stdout));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {n} bad inputs failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(n >= 60, "{n} cases");
}

#[test]
fn output_failures_and_help_end_with_documented_exit_codes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let limit = Duration::from_secs(120);
    // A failed write to stdout is exit code 6, not a panic.
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    for a in [
        &["rollout", "--rl-steps", "3", "--json"][..],
        &["rollout", "--rl-steps", "3"],
        &["--help"],
        &["rollout", "--help"],
    ] {
        let r = run_in(&args(a), d, Some(full()), limit);
        assert_eq!(r.code, Some(6), "{a:?}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{a:?}: {}", r.stderr);
        if a[0] == "rollout" && a.len() > 2 {
            assert!(r.stderr.contains("cannot write to stdout"), "{}", r.stderr);
        }
    }
    // Every exit code is documented in --help.
    let r = run_in(&args(&["--help"]), d, None, limit);
    assert_eq!(r.code, Some(0));
    for s in rat_bench::error::ExitStatus::ALL {
        assert!(
            r.stdout
                .contains(&format!("  {}  {}", s.code(), s.meaning())),
            "{s:?} missing from --help: {}",
            r.stdout
        );
    }
    // Outside the repository the default policy folder is missing: a visible warning (then the
    // evaluation without policies and without the trot is a usage error).
    let r = run_in(
        &args(&[
            "transfer",
            "--backends",
            "rapier",
            "--terrains",
            "flat",
            "--no-trot",
            "--episodes",
            "1",
            "--out",
            d.join("t").to_str().unwrap(),
        ]),
        d,
        None,
        limit,
    );
    assert!(
        r.stderr
            .contains("warning: no policy directory models/policies here"),
        "{}",
        r.stderr
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
}

/// A tiny training setup: a network of 8 units, 32 RL steps per update, 20-step episodes.
fn tiny_training(d: &Path) -> (String, String) {
    let ppo = std::fs::read_to_string(root().join("models/ppo.toml")).unwrap();
    let ppo = ppo
        .replacen("n_steps = 512", "n_steps = 32", 1)
        .replacen("batch_size = 64", "batch_size = 32", 1)
        .replacen("n_epochs = 10", "n_epochs = 1", 1)
        .replacen("policy_hidden = [64, 64]", "policy_hidden = [8]", 1)
        .replacen("value_hidden = [64, 64]", "value_hidden = [8]", 1);
    let env = std::fs::read_to_string(root().join("models/env.toml")).unwrap();
    let env = env
        .replacen("max_rl_steps = 200", "max_rl_steps = 20", 1)
        .replacen("settle_steps = 500", "settle_steps = 20", 1);
    let (p, e) = (d.join("tiny-ppo.toml"), d.join("tiny-env.toml"));
    std::fs::write(&p, ppo).unwrap();
    std::fs::write(&e, env).unwrap();
    (p.to_str().unwrap().into(), e.to_str().unwrap().into())
}

fn train_args(out: &Path, ppo: &str, env: &str, rl_steps: u64, resume: bool) -> Vec<String> {
    let mut a: Vec<String> = [
        "train",
        "--backend",
        "rapier",
        "--terrain",
        "flat",
        "--rl-steps",
        &rl_steps.to_string(),
        "--out",
        out.to_str().unwrap(),
        "--config",
        ppo,
        "--env",
        env,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if resume {
        a.push("--resume".into());
    }
    a
}

#[test]
fn sigterm_during_training_writes_a_final_checkpoint_and_resume_is_bit_identical() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (ppo, env) = tiny_training(d);
    let limit = Duration::from_secs(300);
    // Run B: a long run, signalled once its first checkpoint exists.
    let b = d.join("b");
    let mut child = Command::new(BIN)
        .args(train_args(&b, &ppo, &env, 1_000_000, false))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !b.join("checkpoint.json").exists() {
        assert!(t0.elapsed() < limit, "no checkpoint");
        assert!(child.try_wait().unwrap().is_none(), "training ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: kill sends SIGTERM to the child this test started.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(7), "{stderr}");
    assert!(
        stderr.contains("interrupted by SIGTERM") && stderr.contains("final checkpoint written"),
        "{stderr}"
    );
    assert!(!b.join(".rat-bench.lock").exists(), "the lock is released");
    let ck = body_of(&b.join("checkpoint.json"));
    let updates = ck["counters"]["updates"].as_u64().unwrap();
    let rl_steps = ck["counters"]["rl_steps"].as_u64().unwrap();
    assert_eq!(rl_steps, updates * 32);
    // Run A: uninterrupted to the same point, then both resumed two updates further.
    let a = d.join("a");
    let r = run_in(&train_args(&a, &ppo, &env, rl_steps, false), d, None, limit);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert_eq!(
        std::fs::read(a.join("policy.json")).unwrap(),
        std::fs::read(b.join("policy.json")).unwrap(),
        "the interrupted run saved exactly the state of an uninterrupted one"
    );
    // A stale lock of a dead process and its temporary file are cleaned up by the next run.
    let mut dead = Command::new("true").spawn().unwrap();
    let pid = dead.id();
    dead.wait().unwrap();
    std::fs::write(b.join(".rat-bench.lock"), format!("{pid}\n")).unwrap();
    std::fs::write(b.join(format!(".checkpoint.json.tmp-{pid}")), b"partial").unwrap();
    for out in [&a, &b] {
        let r = run_in(
            &train_args(out, &ppo, &env, rl_steps + 64, true),
            d,
            None,
            limit,
        );
        assert_eq!(r.code, Some(0), "{}", r.stderr);
    }
    assert!(!b.join(format!(".checkpoint.json.tmp-{pid}")).exists());
    assert_eq!(
        std::fs::read(a.join("policy.json")).unwrap(),
        std::fs::read(b.join("policy.json")).unwrap(),
        "--resume after SIGTERM continues bit-identically"
    );
    // A checkpoint whose env spec is out of range is a typed error on --resume.
    let mut body = body_of(&b.join("checkpoint.json"));
    body["env_spec"]["gait"]["n_div"] = 4_000_000_000u64.into();
    write_file_of(&b.join("checkpoint.json"), "rat-ppo-checkpoint", &body);
    let r = run_in(
        &train_args(&b, &ppo, &env, rl_steps + 128, true),
        d,
        None,
        limit,
    );
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    assert!(
        r.stderr.contains("checkpoint.json") && r.stderr.contains("env_spec.gait.n_div"),
        "{}",
        r.stderr
    );
}
