//! Fuzzing of the JSON loaders of policy files and checkpoints (stable Rust, proptest with a fixed
//! seed and budget): random bytes, the shipped policy cut, flipped and with one JSON value
//! replaced by an extreme one (re-checksummed, so that the content checks are reached), and the
//! corpus of every input that ever failed (`tests/corpus/`). Properties: no panic, bounded
//! allocation (a counting global allocator) and time; a loaded policy acts with finite actions.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use rat_core::policy::Policy;
use rat_policies::checkpoint::{Checkpoint, PolicyFile};
use serde_json::Value;
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

struct Counting;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let now = CURRENT.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        PEAK.fetch_max(now, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            let now = CURRENT.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size
                - layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        } else {
            CURRENT.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Loading a file of `n` bytes may allocate at most this much at once: the bytes, the decoded
/// JSON and the rebuilt policy are each a small multiple of the file.
fn alloc_limit(n: usize) -> usize {
    (16 << 20) + 16 * n
}

fn bounded<T>(what: &str, file_bytes: usize, f: impl FnOnce() -> T) -> T {
    let base = CURRENT.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let t0 = Instant::now();
    let out = f();
    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(base);
    assert!(
        peak <= alloc_limit(file_bytes),
        "{what}: allocated {peak} bytes at once for a {file_bytes}-byte file"
    );
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "{what}: took {:?}",
        t0.elapsed()
    );
    out
}

fn shipped_policy() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/policies/rapier-flat/policy.json")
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

fn encode(format: &str, body: &[u8]) -> Vec<u8> {
    let mut out = format!(
        "{{\"format\":\"{format}\",\"version\":1,\"crc32\":\"{:08x}\",\"body_bytes\":{},\"body\":\n",
        crc32(body),
        body.len()
    )
    .into_bytes();
    out.extend_from_slice(body);
    out.extend_from_slice(b"\n}\n");
    out
}

fn body(bytes: &[u8]) -> Value {
    let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
    serde_json::from_slice(bytes[nl + 1..].strip_suffix(b"\n}\n").unwrap()).unwrap()
}

/// Loads `bytes` as a policy file and as a checkpoint; a loaded policy must act finitely.
fn load_both(dir: &Path, bytes: &[u8]) {
    let p = dir.join("f.json");
    std::fs::write(&p, bytes).unwrap();
    if let Ok(f) = PolicyFile::load(&p) {
        let mut policy = f.to_policy();
        let obs = vec![0.5; f.policy.observation_dim];
        let mut act = vec![0.0; f.policy.action_dim];
        // A typed error (a non-finite action) is fine; NaN actions returned as Ok are not.
        if policy.act(&obs, &mut act).is_ok() {
            assert!(act.iter().all(|a| a.is_finite()), "{act:?}");
        }
    }
    let _ = Checkpoint::load(&p);
}

/// The leaves (numbers, strings, booleans) of a JSON value, as JSON pointers.
fn leaves(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                leaves(x, format!("{at}/{k}"), out)
            }
        }
        // Long parameter arrays: a few entries are enough.
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate().take(4) {
                leaves(x, format!("{at}/{i}"), out)
            }
        }
        _ => out.push(at),
    }
}

fn extreme() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        Just(Value::from(0)),
        Just(Value::from(-1)),
        Just(Value::from(-1.0)),
        Just(Value::from(u64::MAX)),
        Just(Value::from(4_000_000_000u64)),
        Just(Value::from(i64::MIN)),
        Just(Value::from(1e308)),
        Just(Value::from(-1e308)),
        Just(Value::from(1e-300)),
        Just(Value::from("x")),
        Just(Value::from(true)),
        Just(Value::from(vec![4096; 16])),
        Just(serde_json::json!([])),
        Just(serde_json::json!({})),
        any::<f64>()
            .prop_filter("finite", |v| v.is_finite())
            .prop_map(Value::from),
    ]
}

fn runner(seed: u8, cases: u32) -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
    )
}

#[test]
fn one_json_value_replaced_never_panics_and_stays_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(shipped_policy()).unwrap();
    let base = body(&bytes);
    let mut spots = vec![];
    leaves(&base, String::new(), &mut spots);
    assert!(spots.len() > 50);
    runner(11, 120)
        .run(&((0..spots.len()), extreme()), |(i, v)| {
            let mut b = base.clone();
            *b.pointer_mut(&spots[i]).unwrap() = v;
            let text = serde_json::to_vec(&b).unwrap();
            let file = encode("rat-ppo-policy", &text);
            let _g = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
            bounded(&spots[i], file.len(), || load_both(dir.path(), &file));
            Ok(())
        })
        .unwrap();
}

#[test]
fn random_bytes_cuts_and_flips_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = std::fs::read(shipped_policy()).unwrap();
    runner(12, 200)
        .run(&prop::collection::vec(any::<u8>(), 0..512), |bytes| {
            let _g = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
            bounded("bytes", bytes.len(), || load_both(dir.path(), &bytes));
            // The same bytes as a body behind a valid header.
            let file = encode("rat-ppo-policy", &bytes);
            bounded("body", file.len(), || load_both(dir.path(), &file));
            Ok(())
        })
        .unwrap();
    runner(13, 40)
        .run(&(0..shipped.len(), any::<u8>()), |(at, byte)| {
            let _g = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
            bounded("cut", at, || load_both(dir.path(), &shipped[..at]));
            let mut flipped = shipped.clone();
            flipped[at] = byte;
            bounded("flip", flipped.len(), || load_both(dir.path(), &flipped));
            Ok(())
        })
        .unwrap();
}

#[test]
fn every_corpus_case_is_replayed_and_rejected() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let tmp = tempfile::tempdir().unwrap();
    let shipped = body(&std::fs::read(shipped_policy()).unwrap());
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| !p.ends_with("README.md"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{} corpus files", files.len());
    for f in files {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = if name.ends_with(".patch.json") {
            // JSON-pointer replacements of the shipped policy, re-checksummed.
            let patch: Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
            let mut b = shipped.clone();
            for r in patch["replace"].as_array().unwrap() {
                let at = r["pointer"].as_str().unwrap();
                *b.pointer_mut(at)
                    .unwrap_or_else(|| panic!("{name}: no {at}")) = r["value"].clone();
            }
            encode("rat-ppo-policy", &serde_json::to_vec(&b).unwrap())
        } else {
            std::fs::read(&f).unwrap()
        };
        let p = tmp.path().join(&name);
        std::fs::write(&p, &bytes).unwrap();
        let _g = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
        let r = bounded(&name, bytes.len(), || PolicyFile::load(&p));
        assert!(r.is_err(), "{name} was accepted");
        let _ = bounded(&name, bytes.len(), || Checkpoint::load(&p));
    }
}
