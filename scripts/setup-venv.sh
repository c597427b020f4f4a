#!/usr/bin/env bash
# Creates the project's Python venv (.venv) with the engines' wheels and links MuJoCo's library into
# native/mujoco/ where the build finds it; then installs the Python package's pinned dependencies
# (bindings/python/requirements.txt: gymnasium, pytest, maturin, Ray) and builds and installs the
# package `rat_locomotion` itself (scripts/python-package.sh; RAT_SKIP_PYTHON_PACKAGE=1 skips the
# build; RAT_PYTHON_SB3=1 adds Stable-Baselines3 and torch, bindings/python/requirements-sb3.txt).
# Idempotent: a second run only checks (stamps of the requirement files and of the sources).
#
#   scripts/setup-venv.sh            # uses /usr/bin/python3 (CPython 3.11 with a shared libpython)
#   RAT_PYTHON=/path/python3.10 scripts/setup-venv.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="${RAT_PYTHON:-/usr/bin/python3}"
venv="$root/.venv"
req="$root/scripts/requirements.txt"

if ! command -v "$py" >/dev/null 2>&1; then
  echo "setup-venv: $py not found; install CPython 3.11 (Debian: apt-get install python3 python3-venv libpython3.11)" >&2
  exit 1
fi
if ! "$py" -c 'import sys; sys.exit(0 if sys.version_info[:2] in ((3, 10), (3, 11)) else 1)'; then
  echo "setup-venv: $py is $("$py" --version 2>&1); pybullet 3.2.7 has wheels for CPython 3.10/3.11 only (set RAT_PYTHON)" >&2
  exit 1
fi
# A venv made by another Python (pyvenv.cfg's version) would install wheels the build cannot load:
# say so, with the command that recreates it, rather than failing later.
if [ -f "$venv/pyvenv.cfg" ]; then
  cfg_field() { sed -n "s/^[[:space:]]*$1[[:space:]]*=[[:space:]]*//p" "$venv/pyvenv.cfg" | head -n 1; }
  made="$(cfg_field version)"
  [ -n "$made" ] || made="$(cfg_field version_info)"
  made_by="$(cfg_field executable)"
  [ -n "$made_by" ] || made_by="$(cfg_field home)"
  want="$("$py" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
  if [ "$(printf '%s' "$made" | cut -d. -f1-2)" != "$want" ]; then
    echo "setup-venv: $venv was made by Python ${made:-of unknown version}${made_by:+ ($made_by)}, but this build needs one made by CPython $want ($py); recreate it: rm -rf $venv && ${RAT_PYTHON:+RAT_PYTHON=$RAT_PYTHON }scripts/setup-venv.sh" >&2
    exit 1
  fi
fi
if [ ! -x "$venv/bin/python" ]; then
  "$py" -m venv "$venv" || { echo "setup-venv: creating the venv failed; install python3-venv" >&2; exit 1; }
fi
stamp="$venv/.rat-requirements"
if [ ! -f "$stamp" ] || ! cmp -s "$req" "$stamp"; then
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: -r "$req"
  cp "$req" "$stamp"
fi
pkg="$("$venv/bin/python" -c 'import mujoco, os; print(os.path.dirname(os.path.realpath(mujoco.__file__)))')"
lib="$pkg/libmujoco.so.3.17.0"
if [ ! -f "$lib" ]; then
  echo "setup-venv: $lib missing from the mujoco wheel" >&2
  exit 1
fi
ln -sfn "$lib" "$root/native/mujoco/libmujoco.so.3.17.0"
"$venv/bin/python" - >&2 <<'PY'
import importlib, sys
for name in ("mujoco", "numpy"):
    importlib.import_module(name)
import os
# pybullet prints its build time on import; keep this script's output quiet.
fd = os.dup(1); os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
try:
    import pybullet  # noqa: F401
finally:
    os.dup2(fd, 1)
import mujoco
assert mujoco.__version__ == "3.17.0", mujoco.__version__
PY
# The Python package's dependencies: every one pinned, installed without resolving (--no-deps).
preq="$root/bindings/python/requirements.txt"
pstamp="$venv/.rat-python-requirements"
if [ ! -f "$pstamp" ] || ! cmp -s "$preq" "$pstamp"; then
  t0=$(date +%s)
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: --no-deps -r "$preq"
  cp "$preq" "$pstamp"
  echo "setup-venv: Python package dependencies installed in $(( $(date +%s) - t0 )) s" >&2
fi
# Optional: Stable-Baselines3 and torch (~4.1 GB with torch's CUDA packages; see the file).
if [ -n "${RAT_PYTHON_SB3:-}" ]; then
  sreq="$root/bindings/python/requirements-sb3.txt"
  sstamp="$venv/.rat-python-sb3"
  if [ ! -f "$sstamp" ] || ! cmp -s "$sreq" "$sstamp"; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: -r "$sreq"
    cp "$sreq" "$sstamp"
  fi
fi
if [ -z "${RAT_SKIP_PYTHON_PACKAGE:-}" ]; then
  "$root/scripts/python-package.sh"
fi
echo "setup-venv: ready ($venv, MuJoCo library linked into native/mujoco/)" >&2
