#!/usr/bin/env bash
# The whole test suite: prepares the Python venv the MuJoCo and PyBullet backends need (idempotent),
# then runs every test of every crate with every backend compiled in, then the replay viewer's
# tests in headless Chromium (Debian's package, installed when missing and running as root;
# RAT_VIEWER_ALLOW_SKIP=1 turns a missing browser into a skip). Arguments go to `cargo test` and
# skip the viewer's and the Python package's tests. The Python package (bindings/python) is built
# from the same test build, installed into .venv (scripts/python-package.sh) and tested with pytest
# last.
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
  # The Python package: its extension is the cdylib the cargo test build above made.
  "$root/scripts/python-package.sh" || status=$?
  "$root/.venv/bin/python" -m pytest -q -p no:cacheprovider "$root/bindings/python/tests" || status=$?
fi
exit "$status"
