#!/usr/bin/env bash
# Builds the Python package `rat_locomotion` (bindings/python) and installs it into the project's
# venv (.venv). Idempotent: skipped when the stamp (a hash of bindings/ and every Rust source and
# manifest of the workspace) matches the installed one.
#
# The extension is the cdylib `cargo test --workspace --all-features` builds anyway (dev profile,
# dependencies at opt-level 3, the workspace's own target/), so after the Rust tests this builds
# nothing new; it is installed with the Python sources and the PyBullet worker binary into
# site-packages/rat_locomotion/. A distributable wheel: `maturin build --release --auditwheel skip` in
# bindings/python (pyproject.toml).
#
#   scripts/python-package.sh          # build if needed, install if changed
#   RAT_PYTHON_FORCE=1 scripts/python-package.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
venv="$root/.venv"
py="$venv/bin/python"
[ -x "$py" ] || { echo "python-package: no venv; run scripts/setup-venv.sh" >&2; exit 1; }
stamp_file="$venv/.rat-python-package"
stamp="$(
  { git ls-files -co --exclude-standard -- bindings '*.rs' '*Cargo.toml' Cargo.lock build.rs models \
      | grep -v '^target/' | sort | while read -r f; do [ -f "$f" ] && sha256sum "$f"; done; } \
    | sha256sum | cut -d' ' -f1
)"
site="$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
dest="$site/rat_locomotion"
if [ -z "${RAT_PYTHON_FORCE:-}" ] && [ -f "$stamp_file" ] && [ "$(cat "$stamp_file")" = "$stamp" ] && [ -d "$dest" ]; then
  echo "python-package: rat_locomotion up to date in $dest" >&2
  exit 0
fi
t0=$(date +%s)
set +e
cargo test --workspace --all-features --no-run --quiet 2>&1 | grep -v '^  Executable' >&2
built=${PIPESTATUS[0]}
set -e
if [ "$built" -ne 0 ]; then
  echo "python-package: the build failed (cargo test --workspace --all-features --no-run)" >&2
  exit 1
fi
so="$root/target/debug/deps/librat_locomotion_native.so"
worker="$root/target/debug/rat-pybullet-worker"
for f in "$so" "$worker"; do
  [ -f "$f" ] || { echo "python-package: $f was not built (see the cargo output above)" >&2; exit 1; }
done
suffix="$("$py" -c 'import sysconfig; print(sysconfig.get_config_var("EXT_SUFFIX"))')"
tmp="$(mktemp -d "$site/.rat_locomotion.XXXXXX")"
cp bindings/python/python/rat_locomotion/*.py "$tmp/"
cp "$so" "$tmp/_native$suffix"
cp "$worker" "$tmp/rat-pybullet-worker"
# A minimal dist-info so that pip lists (and can uninstall) the package.
version="$(sed -n 's/^version = "\(.*\)"/\1/p' bindings/python/pyproject.toml | head -1)"
rm -rf "$site"/rat_locomotion-*.dist-info
di="$site/rat_locomotion-$version.dist-info"
mkdir -p "$di"
printf 'Metadata-Version: 2.1\nName: rat_locomotion\nVersion: %s\n' "$version" > "$di/METADATA"
printf 'rat_locomotion\n' > "$di/top_level.txt"
printf 'scripts/python-package.sh\n' > "$di/INSTALLER"
rm -rf "$dest"
mv "$tmp" "$dest"
( cd "$site" && find rat_locomotion "$(basename "$di")" -type f | sed 's/$/,,/' > "$di/RECORD" )
"$py" -c 'import rat_locomotion, sys; print("python-package: rat_locomotion installed, engines:", ", ".join(rat_locomotion.engines()), file=sys.stderr)'
echo "$stamp" > "$stamp_file"
echo "python-package: done in $(( $(date +%s) - t0 )) s" >&2
