//! `rat-bench` built with the `mujoco` feature starts, prints help and runs Rapier without the
//! MuJoCo library, and names `scripts/setup-venv.sh` when MuJoCo is asked for; with the library, a
//! command that asks for MuJoCo runs in `rat-bench-mujoco` with the same output and exit code.
//!
//! The library is hidden from copies of the two executables by rewriting their RUNPATH (the only
//! place they look for it, besides `LD_LIBRARY_PATH`, which is removed, and the system's
//! directories) to a directory that does not exist; a control checks that the copy of
//! `rat-bench-mujoco` then cannot start.
#![cfg(feature = "mujoco")]

use rat_bench::engines::{MUJOCO_EXECUTABLE, MUJOCO_SONAME};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const RAT_BENCH: &str = env!("CARGO_BIN_EXE_rat-bench");
const RAT_BENCH_MUJOCO: &str = env!("CARGO_BIN_EXE_rat-bench-mujoco");

/// What the tests need of an ELF64 little-endian executable's dynamic section.
struct Dynamic {
    /// The `DT_NEEDED` names.
    needed: Vec<String>,
    /// File offset and length (without the NUL) of the `DT_RUNPATH` string.
    runpath: Option<(usize, usize)>,
}

fn u16_at(b: &[u8], o: usize) -> usize {
    u16::from_le_bytes(b[o..o + 2].try_into().unwrap()) as usize
}
fn u32_at(b: &[u8], o: usize) -> usize {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as usize
}
fn u64_at(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().unwrap())
}

fn dynamic(b: &[u8]) -> Dynamic {
    assert_eq!(&b[..6], b"\x7fELF\x02\x01", "an ELF64 little-endian file");
    let (shoff, shentsize, shnum) = (u64_at(b, 0x28) as usize, u16_at(b, 0x3a), u16_at(b, 0x3c));
    let section = |i: usize| shoff + i * shentsize;
    // Section header fields: sh_type at 4, sh_offset at 24, sh_size at 32, sh_link at 40.
    let dynamic = (0..shnum)
        .map(section)
        .find(|&s| u32_at(b, s + 4) == 6)
        .expect("a dynamic section");
    let strtab = u64_at(b, section(u32_at(b, dynamic + 40)) + 24) as usize;
    let (start, size) = (
        u64_at(b, dynamic + 24) as usize,
        u64_at(b, dynamic + 32) as usize,
    );
    let string = |offset: usize| {
        let o = strtab + offset;
        let len = b[o..].iter().position(|&c| c == 0).unwrap();
        (o, len)
    };
    let mut out = Dynamic {
        needed: vec![],
        runpath: None,
    };
    for entry in (start..start + size).step_by(16) {
        let (tag, value) = (u64_at(b, entry), u64_at(b, entry + 8) as usize);
        match tag {
            1 => {
                let (o, len) = string(value);
                out.needed
                    .push(String::from_utf8_lossy(&b[o..o + len]).into_owned());
            }
            29 => out.runpath = Some(string(value)),
            _ => {}
        }
    }
    out
}

/// Copies `exe` into `dir` with its RUNPATH rewritten to `$ORIGIN/no-mujoco` (which does not
/// exist), in place: the new string is shorter and NUL-padded.
fn copy_without_runpath(exe: &str, dir: &Path) -> PathBuf {
    let mut bytes = std::fs::read(exe).unwrap();
    let (offset, len) = dynamic(&bytes)
        .runpath
        .expect("the executables carry the RUNPATH of native/mujoco");
    let hidden = b"$ORIGIN/no-mujoco";
    assert!(len >= hidden.len(), "RUNPATH of {len} bytes");
    bytes[offset..offset + len].fill(0);
    bytes[offset..offset + hidden.len()].copy_from_slice(hidden);
    let to = dir.join(Path::new(exe).file_name().unwrap());
    std::fs::write(&to, bytes).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&to, std::fs::Permissions::from_mode(0o755)).unwrap();
    assert!(!dir.join("no-mujoco").exists());
    to
}

fn run(exe: &Path, args: &[&str]) -> Output {
    Command::new(exe)
        .args(args)
        .env_remove("LD_LIBRARY_PATH")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

/// The JSON of a rollout without its timing fields, as text.
fn without_timings(stdout: &[u8]) -> String {
    let mut v: serde_json::Value = serde_json::from_slice(stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(stdout)));
    let map = v.as_object_mut().unwrap();
    for timing in ["wall_seconds", "physics_steps_per_second"] {
        assert!(map.remove(timing).is_some(), "{timing} in the JSON");
    }
    serde_json::to_string_pretty(&v).unwrap()
}

#[test]
fn rat_bench_does_not_link_the_mujoco_library_and_its_sibling_does() {
    let plain = dynamic(&std::fs::read(RAT_BENCH).unwrap());
    let linked = dynamic(&std::fs::read(RAT_BENCH_MUJOCO).unwrap());
    assert!(
        !plain.needed.iter().any(|n| n.starts_with("libmujoco")),
        "rat-bench needs {:?}",
        plain.needed
    );
    assert!(
        linked.needed.iter().any(|n| n == MUJOCO_SONAME),
        "rat-bench-mujoco needs {:?}",
        linked.needed
    );
    assert!(RAT_BENCH_MUJOCO.ends_with(MUJOCO_EXECUTABLE));
}

#[test]
fn without_the_library_rat_bench_starts_runs_rapier_and_names_the_setup_script() {
    let dir = tempfile::tempdir().unwrap();
    let rat_bench = copy_without_runpath(RAT_BENCH, dir.path());
    let sibling = copy_without_runpath(RAT_BENCH_MUJOCO, dir.path());
    // Control: the library is hidden, so the executable that links it cannot start.
    let control = run(&sibling, &["--help"]);
    let stderr = String::from_utf8_lossy(&control.stderr);
    assert_eq!(control.status.code(), Some(127), "{stderr}");
    assert!(stderr.contains(MUJOCO_SONAME), "{stderr}");

    let help = run(&rat_bench, &["--help"]);
    assert_eq!(help.status.code(), Some(0));
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        text.contains("Exit codes:") && text.contains("4  engine unavailable"),
        "{text}"
    );

    let args = [
        "rollout",
        "--backend",
        "rapier",
        "--rl-steps",
        "5",
        "--json",
    ];
    let hidden = run(&rat_bench, &args);
    assert_eq!(
        hidden.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&hidden.stderr)
    );
    let present = run(Path::new(RAT_BENCH), &args);
    assert_eq!(
        without_timings(&hidden.stdout),
        without_timings(&present.stdout)
    );

    let out_dir = dir.path().join("transfer");
    let out_arg = out_dir.to_str().unwrap();
    for args in [
        &["rollout", "--backend", "mujoco", "--rl-steps", "5"][..],
        // The default engines of transfer (all compiled in) include MuJoCo: the error comes
        // before any work, so --out is not even created.
        &["transfer", "--episodes", "1", "--out", out_arg][..],
        &["export-models", "--dir", out_arg][..],
    ] {
        let o = run(&rat_bench, args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(4), "{args:?}: {stderr}");
        assert!(
            stderr.contains("scripts/setup-venv.sh") && stderr.contains(MUJOCO_SONAME),
            "{args:?}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(o.stdout.is_empty());
        assert!(!out_dir.exists(), "{args:?} did work before the error");
    }

    // With the library but without the sibling: the error names the missing executable.
    let alone = dir.path().join("alone");
    std::fs::create_dir(&alone).unwrap();
    let lone = alone.join("rat-bench");
    std::fs::copy(RAT_BENCH, &lone).unwrap();
    let o = run(
        &lone,
        &["rollout", "--backend", "mujoco", "--rl-steps", "5"],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{stderr}");
    assert!(
        stderr.contains(&alone.join(MUJOCO_EXECUTABLE).display().to_string())
            && stderr.contains("scripts/setup-venv.sh"),
        "{stderr}"
    );
}

#[test]
fn with_the_library_rat_bench_runs_mujoco_in_its_sibling_with_the_same_output_and_exit_code() {
    let args = [
        "rollout",
        "--backend",
        "mujoco",
        "--terrain",
        "planks",
        "--rl-steps",
        "20",
        "--json",
    ];
    let through = run(Path::new(RAT_BENCH), &args);
    let direct = run(Path::new(RAT_BENCH_MUJOCO), &args);
    assert_eq!(
        through.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&through.stderr)
    );
    assert_eq!(direct.status.code(), Some(0));
    let json = without_timings(&through.stdout);
    assert_eq!(json, without_timings(&direct.stdout));
    assert!(json.contains("\"backend\": \"mujoco\""), "{json}");
    // A failure in the sibling keeps its exit code and message.
    for args in [
        &["rollout", "--backend", "mujoco", "--rl-steps", "0"][..],
        &["rollout", "--backend", "mujoco", "--terrain", "lava"][..],
    ] {
        let through = run(Path::new(RAT_BENCH), args);
        let direct = run(Path::new(RAT_BENCH_MUJOCO), args);
        assert_ne!(through.status.code(), Some(0), "{args:?}");
        assert_eq!(through.status.code(), direct.status.code(), "{args:?}");
        assert_eq!(through.stderr, direct.stderr, "{args:?}");
    }
}
