#!/usr/bin/env bash
# Regenerates reports/attribution/: the gap attribution of the shipped MuJoCo-trained policies and
# the open-loop trot against Rapier and PyBullet (rigid twin), and of the faithful twin's planks
# policy (models/policies-faithful/planks). Usage: scripts/attribution_report.sh [RAT_BENCH]
# (default: target/release/rat-bench, built with --features mujoco,pybullet). Run from the
# repository root; each case writes reports/attribution/<case>/ (attribution.md, .json,
# waterfall.svg).
set -euo pipefail
bench=${1:-target/release/rat-bench}
out=reports/attribution
faithful=(--robot models/robot/rat-faithful.toml --env models/env-faithful.toml)
run() {
    local name=$1
    shift
    echo "== $name" >&2
    "$bench" attribute --episodes 10 --threads 2 --out "$out/$name" "$@" >/dev/null
}
for to in rapier pybullet; do
    sweep=()
    # The sweep is 10 more evaluations of the target: on Rapier only (PyBullet's are 10x slower).
    [ "$to" = rapier ] && sweep=(--sweep)
    run "trot-flat-mujoco-$to" --policy trot --from mujoco --to "$to" --terrain flat "${sweep[@]}"
    run "flat-mujoco-$to" --policy models/policies/flat/policy.json --from mujoco --to "$to" \
        --terrain flat "${sweep[@]}"
    run "planks-mujoco-$to" --policy models/policies/planks/policy.json --from mujoco --to "$to" \
        --terrain planks
    run "faithful-planks-mujoco-$to" --policy models/policies-faithful/planks/policy.json \
        --from mujoco --to "$to" --terrain planks "${faithful[@]}"
done
