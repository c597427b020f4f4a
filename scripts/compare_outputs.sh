#!/usr/bin/env bash
# Runs two rat-bench binaries on a fixed set of cheap commands and diffs their outputs, timing
# fields aside: a refactor of the CLI or the evaluation library must leave every figure unchanged.
#
#   scripts/compare_outputs.sh OLD_BIN NEW_BIN [WORK_DIR]
#
# Both binaries should be built with the same engines (e.g. `--features mujoco,pybullet`); set
# ENGINES (default "mujoco rapier pybullet") to the engines both have. TRAIN=0 skips the two short
# training runs and the curves drawn from them. Run from anywhere; the commands run in the
# workspace root (they read models/). Exits 1 if any output differs, listing each difference.
set -uo pipefail
if [ $# -lt 2 ]; then
    sed -n '2,11p' "$0"
    exit 2
fi
old_bin="$(realpath "$1")"
new_bin="$(realpath "$2")"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
work="${3:-$(mktemp -d /tmp/rat-compare.XXXXXX)}"
engines="${ENGINES:-mujoco rapier pybullet}"
train="${TRAIN:-1}"
mkdir -p "$work/old" "$work/new"
cd "$root"

# JSON without the fields that measure time (wall/CPU seconds, rates per second, memory), keys
# sorted; checkpoints and policy files also without their header (its checksum covers the times).
strip_json() {
    python3 - "$1" <<'EOF'
import json, sys
T = {"wall_seconds", "cpu_seconds", "steps_per_second", "total_wall_seconds",
     "physics_steps_per_second", "rl_steps_per_second", "collect_seconds", "update_seconds",
     "peak_rss_mb", "wall_s", "raw_steps_per_second", "env_steps_per_second",
     "raw_steps_per_wall_second", "env_steps_per_wall_second", "overhead_ratio",
     "overhead_percent"}
def strip(o):
    if isinstance(o, dict):
        return {k: strip(v) for k, v in o.items() if k not in T}
    if isinstance(o, list):
        return [strip(v) for v in o]
    return o
text = open(sys.argv[1]).read()
start = min([i for i in (text.find("{"), text.find("[")) if i >= 0], default=0)
v = json.loads(text[start:])
if isinstance(v, dict) and "body" in v and "crc32" in v:
    v = v["body"]
print(json.dumps(strip(v), indent=1, sort_keys=True))
EOF
}

# A progress.csv without its *_seconds columns.
strip_csv() {
    python3 - "$1" <<'EOF'
import sys
rows = [l.rstrip("\n").split(",") for l in open(sys.argv[1])]
keep = [i for i, h in enumerate(rows[0]) if not h.endswith("_seconds")]
for r in rows:
    print(",".join(r[i] for i in keep))
EOF
}

failures=0
total=0
# compare NAME KIND: KIND is json (stripped), md (the `Evaluated in`/`Wall time` lines and a
# trailing `wall (s)` column dropped), csv (timing columns dropped) or raw (bytes).
compare() {
    local name="$1" kind="$2" a="$work/old/$1" b="$work/new/$1"
    total=$((total + 1))
    : > "$work/diff.txt"
    if [ ! -e "$a" ] || [ ! -e "$b" ]; then
        echo "MISSING $name (old: $( [ -e "$a" ] && echo yes || echo no ), new: $( [ -e "$b" ] && echo yes || echo no ))"
        failures=$((failures + 1))
        return
    fi
    case "$kind" in
        json) diff <(strip_json "$a") <(strip_json "$b") > "$work/diff.txt" ;;
        csv) diff <(strip_csv "$a") <(strip_csv "$b") > "$work/diff.txt" ;;
        md) diff <(sed -E -e 's/Evaluated in [0-9]+ s\.//' -e '/^Wall time: /d' \
                       -e 's/\| [0-9]+\.[0-9]+ \|$/| - |/' "$a") \
                 <(sed -E -e 's/Evaluated in [0-9]+ s\.//' -e '/^Wall time: /d' \
                       -e 's/\| [0-9]+\.[0-9]+ \|$/| - |/' "$b") > "$work/diff.txt" ;;
        raw) cmp -s "$a" "$b" || echo "bytes differ" > "$work/diff.txt" ;;
    esac
    if [ -s "$work/diff.txt" ]; then
        echo "DIFF $name"
        head -20 "$work/diff.txt"
        failures=$((failures + 1))
    else
        echo "same $name"
    fi
    rm -f "$work/diff.txt"
}

# run NAME ARGS...: runs both binaries, stdout to old/NAME and new/NAME (stderr to NAME.err);
# `@OUT@` in an argument is replaced by each binary's output directory.
run() {
    local name="$1"
    shift
    for side in old new; do
        local bin="$old_bin"
        [ "$side" = new ] && bin="$new_bin"
        local args=()
        for a in "$@"; do args+=("${a//@OUT@/$work/$side}"); done
        "$bin" "${args[@]}" > "$work/$side/$name" 2> "$work/$side/$name.err" \
            || echo "exit $? from $side: $bin ${args[*]} (see $work/$side/$name.err)"
        # Output paths printed on stdout name the side's own directory.
        sed -i "s#$work/$side#OUT#g" "$work/$side/$name"
    done
}

planks_policy=models/policies/planks/policy.json
flat_policy=models/policies/flat/policy.json
for e in $engines; do
    run "rollout-$e-planks.json" rollout --backend "$e" --terrain planks --policy "$planks_policy" --json
    compare "rollout-$e-planks.json" json
    run "rollout-$e-logs-trot.json" rollout --backend "$e" --terrain logs --policy trot --rl-steps 80 --seed 3 --json
    compare "rollout-$e-logs-trot.json" json
    run "rollout-$e-flat.txt" rollout --backend "$e" --terrain flat --policy "$flat_policy" --rl-steps 60
    compare "rollout-$e-flat.txt" raw
    run "evaluate-$e-planks.json" evaluate --backend "$e" --terrain planks --episodes 3 --rl-steps 100 \
        --threads 2 trot "$planks_policy" --json
    compare "evaluate-$e-planks.json" json
    run "evaluate-$e-stairs.md" evaluate --backend "$e" --terrain stairs --episodes 2 --first-seed 5 \
        trot models/policies/stairs/policy.json
    compare "evaluate-$e-stairs.md" raw
    run "gait-$e.txt" gait --backend "$e" --terrain planks --out "@OUT@/gait-$e" \
        trot=trot learned="$planks_policy"
    compare "gait-$e.txt" raw
    for f in trot_feet_world.svg trot_feet_hip.svg trot_trace.csv learned_feet_world.svg \
        learned_feet_hip.svg learned_trace.csv feet_world_compare.svg; do
        compare "gait-$e/$f" raw
    done
done
backends="$(echo "$engines" | tr ' ' ',')"
run report-trot.md report --trot-only --backends "$backends" --episodes 1 --rl-steps 40
compare report-trot.md md
run report-trot.json report --trot-only --backends "$backends" --episodes 1 --rl-steps 40 --json
compare report-trot.json json
run report-trot-stats.md report --trot-only --backends "$backends" --episodes 3 --rl-steps 30
compare report-trot-stats.md md
run report-trot-stats.json report --trot-only --backends "$backends" --episodes 3 --rl-steps 30 --json
compare report-trot-stats.json json
run conformance.json conformance --backends "$backends" --out "@OUT@/conformance" --json
compare conformance.json json
compare conformance/report.json json
compare conformance/energy_drift.svg raw
if [ "$train" = 1 ]; then
    for e in rapier mujoco; do
        case " $engines " in *" $e "*) ;; *) continue ;; esac
        run "train-$e.json" train --backend "$e" --terrain flat --rl-steps 2048 --seed 3 --envs 2 \
            --out "@OUT@/train-$e" --json
        compare "train-$e.json" json
        compare "train-$e/policy.json" raw
        compare "train-$e/checkpoint.json" json
        compare "train-$e/progress.csv" csv
    done
    # Curves of the old binary's runs, drawn by both binaries.
    dirs="$work/old/train-rapier"
    [ -d "$work/old/train-mujoco" ] && dirs="$dirs,$work/old/train-mujoco"
    run curves.md curves --series "both=$dirs" --series "rapier=$work/old/train-rapier" \
        --target 50 --out "@OUT@/curves.svg"
    compare curves.md raw
    compare curves.svg raw
    run curves.json curves --series "both=$dirs" --x physics_steps --y mean_distance_m \
        --fraction 0.5 --out "@OUT@/curves2.svg" --json
    compare curves.json json
    compare curves2.svg raw
fi
echo "$((total - failures)) of $total outputs identical (work directory: $work)"
[ "$failures" = 0 ]
