#!/usr/bin/env bash
# The replay viewer's whole test: the checked-in template is current, the sample pages are made
# and under the size budget, and the browser test passes in headless Chromium.
#
#   viewer/tests/run.sh [--screenshot PATH] [--report PATH] [--keep DIR]
#
# Needs python3 and Debian's chromium (viewer/tests/setup-chromium.sh installs it; another binary:
# RAT_CHROMIUM=/path). A missing Chromium fails the run, unless RAT_VIEWER_ALLOW_SKIP=1, when it
# skips with a message instead. Exits non-zero on any failure.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
viewer="$(dirname "$here")"
py="${PYTHON:-python3}"
screenshot=""
report=""
keep=""
while [ $# -gt 0 ]; do
  case "$1" in
    --screenshot) screenshot="$2"; shift 2 ;;
    --report) report="$2"; shift 2 ;;
    --keep) keep="$2"; shift 2 ;;
    *) echo "usage: $0 [--screenshot PATH] [--report PATH] [--keep DIR]" >&2; exit 2 ;;
  esac
done
start=$(date +%s%N)

chromium="${RAT_CHROMIUM:-/usr/bin/chromium}"
if ! [ -x "$chromium" ]; then
  if [ "${RAT_VIEWER_ALLOW_SKIP:-0}" = "1" ]; then
    echo "viewer test: SKIPPED: no Chromium at $chromium (RAT_VIEWER_ALLOW_SKIP=1); install it with viewer/tests/setup-chromium.sh"
    exit 0
  fi
  echo "viewer test: FAIL: no Chromium at $chromium; install Debian's package with viewer/tests/setup-chromium.sh (apt-get install chromium), or set RAT_VIEWER_ALLOW_SKIP=1 to skip" >&2
  exit 1
fi

if [ -n "$keep" ]; then
  work="$keep"
  mkdir -p "$work"
else
  work="$(mktemp -d)"
  trap 'rm -rf "$work"' EXIT
fi

echo "== the template is built from viewer/src"
"$py" "$viewer/tools/build_template.py" --check

echo "== sample pages"
"$py" "$viewer/tools/make_sample.py" --out "$work/sample.html" --json "$work/sample.json"
"$py" "$viewer/tools/make_sample.py" --out "$work/plain.html" --plain --duration 2
"$py" "$viewer/tools/make_sample.py" --out "$work/big.html" --no-fall
big=$(stat -c %s "$work/big.html")
limit=5000000
if [ "$big" -ge "$limit" ]; then
  echo "FAIL  3 engines x 565 frames x 40 bodies: page of $big bytes, over the $limit-byte budget"
  exit 1
fi
echo "ok    3 engines x 565 frames x 40 bodies: page of $big bytes (budget $limit)"

echo "== browser test ($("$chromium" --version 2>/dev/null | head -1))"
args=(--page "$work/sample.html" --recording "$work/sample.json" --plain-page "$work/plain.html" --template "$viewer/replay.html" --chromium "$chromium" --browser-log "$work/chromium.log")
[ -n "$screenshot" ] && args+=(--screenshot "$screenshot")
[ -n "$report" ] && args+=(--report "$report")
status=0
"$py" "$here/browser_test.py" "${args[@]}" || status=$?
if [ "$status" -ne 0 ]; then
  echo "viewer test: FAILED (Chromium's own log: $work/chromium.log${keep:+, kept})"
  [ -z "$keep" ] && tail -n 20 "$work/chromium.log" 2>/dev/null | grep -v 'dbus' || true
fi
ms=$(( ($(date +%s%N) - start) / 1000000 ))
printf 'viewer test: %d.%01d s\n' $((ms / 1000)) $(((ms % 1000) / 100))
exit "$status"
