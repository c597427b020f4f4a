#!/usr/bin/env bash
# The browser test on a real page: `rat-bench replay` records the open-loop trot on every engine
# of the build and writes its page, which browser_test.py opens in headless Chromium.
#
#   viewer/tests/real_page.sh [--all-features] [--release] [--terrain T] [--rl-steps N]
#                             [--screenshot PNG] [--report JSON] [--keep DIR]
#
# Builds rat-bench first (`cargo build --bins`, Rapier alone; `--all-features`: MuJoCo, Rapier and
# PyBullet as `cargo test --workspace --all-features --no-run` builds it, which needs
# scripts/setup-venv.sh; RAT_BENCH=/path/to/rat-bench skips the build).
# Checks the page is under 5 MB, then every check of browser_test.py: no console errors, the trunk
# of each engine drawn where its recorded pose projects at three slider times and moving by the
# recorded distance, the engines' trunks apart on the screen by their recorded separation in the
# overlay (with more than one engine), the playback at the recorded frame rate. A missing
# Chromium fails the run unless RAT_VIEWER_ALLOW_SKIP=1 (then it skips with a message).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
viewer="$(dirname "$here")"
root="$(dirname "$viewer")"
py="${PYTHON:-python3}"
features=()
profile=debug
terrain=flat
rl_steps=200
screenshot=""
report=""
keep=""
while [ $# -gt 0 ]; do
  case "$1" in
    --all-features) features=(--all-features); shift ;;
    --release) profile=release; shift ;;
    --terrain) terrain="$2"; shift 2 ;;
    --rl-steps) rl_steps="$2"; shift 2 ;;
    --screenshot) screenshot="$2"; shift 2 ;;
    --report) report="$2"; shift 2 ;;
    --keep) keep="$2"; shift 2 ;;
    *) echo "usage: $0 [--all-features] [--release] [--terrain T] [--rl-steps N] [--screenshot PNG] [--report JSON] [--keep DIR]" >&2; exit 2 ;;
  esac
done
start=$(date +%s%N)

chromium="${RAT_CHROMIUM:-/usr/bin/chromium}"
if ! [ -x "$chromium" ]; then
  if [ "${RAT_VIEWER_ALLOW_SKIP:-0}" = "1" ]; then
    echo "real-page viewer test: SKIPPED: no Chromium at $chromium (RAT_VIEWER_ALLOW_SKIP=1); install it with viewer/tests/setup-chromium.sh"
    exit 0
  fi
  echo "real-page viewer test: FAIL: no Chromium at $chromium; install Debian's package with viewer/tests/setup-chromium.sh, or set RAT_VIEWER_ALLOW_SKIP=1 to skip" >&2
  exit 1
fi

if [ -n "$keep" ]; then
  work="$keep"
  mkdir -p "$work"
else
  work="$(mktemp -d)"
  trap 'rm -rf "$work"' EXIT
fi

bin="${RAT_BENCH:-}"
if [ -z "$bin" ]; then
  # With every engine: the binary the test suite builds (`cargo test --workspace --all-features`
  # builds rat-bench for its CLI tests with the same features), so that after the suite this is
  # a no-op rather than a second build of the dependencies with other features.
  if [ ${#features[@]} -gt 0 ]; then
    flags=(test --no-run --workspace --all-features)
  else
    flags=(build --bins)
  fi
  [ "$profile" = release ] && flags+=(--release)
  echo "== cargo ${flags[*]}"
  (cd "$root" && cargo "${flags[0]}" -q "${flags[@]:1}")
  bin="$root/target/$profile/rat-bench"
fi

echo "== rat-bench replay --policy trot --terrain $terrain --engines all --seed 0 --rl-steps $rl_steps"
(cd "$root" && "$bin" replay --policy trot --terrain "$terrain" --engines all --seed 0 \
  --rl-steps "$rl_steps" --out "$work" --json) > "$work/replay-run.json"
"$py" - "$work/replay-run.json" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
for run in r["runs"]:
    print(f"      {run['engine']}: {run['frames']} frames, {run['distance_m']:.3f} m, {run['ended']}, rollout {run['rollout_seconds']:.2f} s")
print(f"      recorded in {r['record_seconds']:.2f} s, written in {r['write_seconds']:.3f} s, {r['total_seconds']:.2f} s in all")
ok = r["page_bytes"] < 5_000_000
print(("ok    " if ok else "FAIL  ") + f"page of {r['page_bytes']} bytes ({len(r['runs'])} engines x {r['runs'][0]['frames']} frames, budget 5000000)")
sys.exit(0 if ok else 1)
EOF

echo "== browser test on the real page ($("$chromium" --version 2>/dev/null | head -1))"
args=(--page "$work/replay.html" --recording "$work/replay.json" --template "$viewer/replay.html" --chromium "$chromium" --browser-log "$work/chromium.log")
[ -n "$screenshot" ] && args+=(--screenshot "$screenshot")
[ -n "$report" ] && args+=(--report "$report")
status=0
"$py" "$here/browser_test.py" "${args[@]}" || status=$?
if [ "$status" -ne 0 ]; then
  echo "real-page viewer test: FAILED (Chromium's own log: $work/chromium.log${keep:+, kept})"
  [ -z "$keep" ] && tail -n 20 "$work/chromium.log" 2>/dev/null | grep -v 'dbus' || true
fi
ms=$(( ($(date +%s%N) - start) / 1000000 ))
printf 'real-page viewer test: %d.%01d s\n' $((ms / 1000)) $(((ms % 1000) / 100))
exit "$status"
