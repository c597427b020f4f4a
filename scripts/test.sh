#!/usr/bin/env bash
# The whole test suite: prepares the Python venv the MuJoCo and PyBullet backends need (idempotent),
# then runs every test of every crate with every backend compiled in, then the replay viewer's
# tests in headless Chromium (Debian's package, installed when missing and running as root;
# RAT_VIEWER_ALLOW_SKIP=1 turns a missing browser into a skip). Arguments go to `cargo test` and
# skip the viewer's tests.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup-venv.sh"
cd "$root"
status=0
cargo test --workspace --all-features --no-fail-fast "$@" || status=$?
if [ $# -eq 0 ]; then
  if ! [ -x "${RAT_CHROMIUM:-/usr/bin/chromium}" ] && [ "$(id -u)" = 0 ]; then
    viewer/tests/setup-chromium.sh
  fi
  # The template, the synthetic sample, then a real page: the trot on every engine.
  viewer/tests/run.sh || status=$?
  viewer/tests/real_page.sh --all-features || status=$?
fi
exit "$status"
