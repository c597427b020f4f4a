#!/usr/bin/env bash
# The whole test suite: prepares the Python venv the MuJoCo and PyBullet backends need (idempotent),
# then runs every test of every crate with every backend compiled in.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup-venv.sh"
cd "$root"
exec cargo test --workspace --all-features --no-fail-fast "$@"
