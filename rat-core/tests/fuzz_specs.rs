//! Fuzzing of the TOML spec loaders (`EnvSpec`, `RobotSpec`, `TerrainSpec`) and of
//! `CompiledScene::new` on whatever they accept, on stable Rust with proptest and a fixed seed and
//! budget: byte-level inputs, and the shipped files with one number replaced by an extreme or
//! random value. Properties: no panic, at most [`ALLOC_LIMIT`] bytes allocated at once, and at
//! most [`TIME_LIMIT`] per input. `tests/corpus/` holds every input that ever failed; each is
//! replayed.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Counts the bytes allocated at once and their peak.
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

/// The most bytes one input may make the loaders allocate beyond what was allocated before.
const ALLOC_LIMIT: usize = 64 << 20;
/// The longest one input may take.
const TIME_LIMIT: Duration = Duration::from_secs(5);

/// Tests run in parallel threads of one process: the allocation bound is checked under a lock so
/// that another test's allocations do not count.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `f`, checking its peak extra allocation and its time.
fn bounded<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let base = CURRENT.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let t0 = Instant::now();
    let out = f();
    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(base);
    assert!(
        peak <= ALLOC_LIMIT,
        "{what}: allocated {peak} bytes at once"
    );
    assert!(
        t0.elapsed() <= TIME_LIMIT,
        "{what}: took {:?}",
        t0.elapsed()
    );
    out
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Env,
    Robot,
    Terrain,
}

/// Loads `text` as a spec of `kind` and, if it loads, compiles a scene with it (shipped specs
/// for the rest). Errors are fine; a panic, an unbounded allocation or time is not.
fn load_and_compile(kind: Kind, text: &str) -> Result<(), String> {
    let (robot, terrain, env) = match kind {
        Kind::Env => (
            RobotSpec::shipped(),
            TerrainSpec::named("planks").unwrap(),
            EnvSpec::from_toml_str(text, "fuzz").map_err(|e| e.to_string())?,
        ),
        Kind::Robot => (
            RobotSpec::from_toml_str(text, "fuzz").map_err(|e| e.to_string())?,
            TerrainSpec::named("planks").unwrap(),
            EnvSpec::shipped(),
        ),
        Kind::Terrain => (
            RobotSpec::shipped(),
            TerrainSpec::from_toml_str(text, "fuzz").map_err(|e| e.to_string())?,
            EnvSpec::shipped(),
        ),
    };
    CompiledScene::new(Scene { robot, terrain }, env)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

fn shipped_text(kind: Kind) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let p = match kind {
        Kind::Env => root.join("models/env.toml"),
        Kind::Robot => root.join("models/robot/rat.toml"),
        Kind::Terrain => root.join("models/terrains/planks.toml"),
    };
    std::fs::read_to_string(p).unwrap()
}

/// The byte ranges of the numbers of a TOML text (outside comments).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = vec![];
    let mut i = 0;
    let mut in_comment = false;
    while i < b.len() {
        let c = b[i];
        if c == b'#' {
            in_comment = true;
        } else if c == b'\n' {
            in_comment = false;
        }
        let starts = !in_comment
            && (c.is_ascii_digit() || c == b'-')
            && (i == 0 || matches!(b[i - 1], b' ' | b'[' | b','));
        if starts {
            let s = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b"-+.".contains(&b[i])) {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// Extreme and random replacements for a number.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("0".to_string()),
        Just("-1".to_string()),
        Just("4294967295".to_string()),
        Just("4000000000".to_string()),
        Just("9223372036854775807".to_string()),
        Just("-9223372036854775808".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e-300".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0.0".to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        any::<u32>().prop_map(|v| v.to_string()),
        (-1e6f64..1e6).prop_map(|v| format!("{v:?}")),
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
fn one_number_replaced_never_panics_and_stays_bounded() {
    for (seed, kind) in [(1u8, Kind::Env), (2, Kind::Robot), (3, Kind::Terrain)] {
        let text = shipped_text(kind);
        let spots = numbers(&text);
        assert!(spots.len() > 10, "{kind:?}: {} numbers", spots.len());
        let strategy = (0..spots.len(), value(), 0..spots.len(), value());
        runner(seed, 400)
            .run(&strategy, |(i, v, j, w)| {
                // One or two numbers replaced (the second only when it is another one).
                let mut edits = vec![(spots[i], v)];
                if j != i {
                    edits.push((spots[j], w));
                }
                edits.sort_by_key(|e| std::cmp::Reverse(e.0.0));
                let mut t = text.clone();
                for ((s, e), v) in edits {
                    t.replace_range(s..e, &v);
                }
                let _g = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
                let _ = bounded(&format!("{kind:?}: {t}"), || load_and_compile(kind, &t));
                Ok(())
            })
            .unwrap();
    }
}

#[test]
fn random_bytes_never_panic_and_stay_bounded() {
    let strategy = (
        prop::collection::vec(any::<u8>(), 0..1024),
        prop::sample::select(vec![Kind::Env, Kind::Robot, Kind::Terrain]),
    );
    runner(4, 300)
        .run(&strategy, |(bytes, kind)| {
            let text = String::from_utf8_lossy(&bytes);
            let _g = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
            let r = bounded("bytes", || load_and_compile(kind, &text));
            prop_assert!(r.is_err(), "random bytes loaded as a {kind:?} spec");
            Ok(())
        })
        .unwrap();
    // Shipped text cut at random places: a truncated file.
    for kind in [Kind::Env, Kind::Robot, Kind::Terrain] {
        let text = shipped_text(kind);
        runner(5, 60)
            .run(&(0..text.len()), |cut| {
                let cut = (0..=cut).rev().find(|&c| text.is_char_boundary(c)).unwrap();
                let _g = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
                let _ = bounded("cut", || load_and_compile(kind, &text[..cut]));
                Ok(())
            })
            .unwrap();
    }
}

#[test]
fn every_corpus_case_is_replayed_and_rejected() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut n = 0;
    for (sub, kind) in [
        ("env", Kind::Env),
        ("robot", Kind::Robot),
        ("terrain", Kind::Terrain),
    ] {
        let mut files: Vec<_> = std::fs::read_dir(dir.join(sub))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        for f in files {
            let _g = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
            let r = bounded(&f.display().to_string(), || {
                let loaded = match kind {
                    Kind::Env => EnvSpec::load(&f).map(|_| ()),
                    Kind::Robot => RobotSpec::load(&f).map(|_| ()),
                    Kind::Terrain => TerrainSpec::load(&f).map(|_| ()),
                };
                match loaded {
                    Ok(()) => load_and_compile(kind, &std::fs::read_to_string(&f).unwrap()),
                    Err(e) => Err(e.to_string()),
                }
            });
            // Each corpus case is one of issue 15's: a typed error, never accepted.
            assert!(r.is_err(), "{} was accepted", f.display());
            n += 1;
        }
    }
    assert!(n >= 13, "{n} corpus cases");
}
