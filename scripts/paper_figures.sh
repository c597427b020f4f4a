#!/usr/bin/env bash
# Regenerates the figures and tables of reports/paper/ from the training runs in RUNS (default
# runs/paper under the workspace, the layout of reports/paper/README.md: hier/<terrain>_s<seed>/ and
# joint/<terrain>_s0/, _s1/ and _s2/) and the shipped policies in models/policies/.
#
#   scripts/paper_figures.sh [RUNS]
#
# Needs rat-bench built with MuJoCo: cargo build --release -p rat-bench --features mujoco
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
runs="${1:-runs/paper}"
bench="${RAT_BENCH:-$root/target/release/rat-bench}"
out="$root/reports/paper"
mkdir -p "$out"
cd "$root"

seeds() { echo "$runs/hier/$1_s0,$runs/hier/$1_s1,$runs/hier/$1_s2"; }

# Fig. 8: training curves (mean +- std over seeds 0, 1, 2) per terrain, return and pass rate, and
# the convergence table (RL steps to 90 % of the final return).
for t in planks uphill logs stairs flat; do
  "$bench" curves --series "$t=$(seeds $t)" --title "Fig. 8: $t (MuJoCo, 3 seeds, mean +- std)" \
    --y-label "mean episode return (last 100 episodes)" --out "$out/fig8_$t.svg" \
    > "$out/convergence_$t.md"
  "$bench" curves --series "$t=$(seeds $t)" --y pass_rate \
    --title "$t: training pass rate (stochastic policy, 3 seeds)" \
    --out "$out/fig8_${t}_pass.svg" > "$out/convergence_${t}_pass.md"
done
"$bench" curves --title "Fig. 8: training curves, MuJoCo, 3 seeds (mean +- std)" \
  --y-label "mean episode return (last 100 episodes)" \
  --series "planks=$(seeds planks)" --series "uphill=$(seeds uphill)" \
  --series "logs=$(seeds logs)" --series "stairs=$(seeds stairs)" \
  --out "$out/fig8.svg" > "$out/convergence.md"

# Joint space (8 motor signals every physics step) against the hierarchical policy, on the same
# physics-step axis; episode returns are not comparable between the action spaces (one reward per
# physics step against one per time cluster), so the comparison is the distance per episode.
for t in flat planks; do
  # Target: 90 % of the hierarchical run's final distance per episode.
  target=$(python3 -c "import csv; r=list(csv.DictReader(open('$runs/hier/${t}_s0/progress.csv'))); print(0.9 * float(r[-1]['mean_distance_m']))")
  "$bench" curves --x physics_steps --y mean_distance_m --target "$target" \
    --title "$t: joint space (seeds 0, 1, 2) vs hierarchical (seed 0), distance per episode" \
    --y-label "mean distance per episode (m, last 100 episodes)" \
    --series "hierarchical=$runs/hier/${t}_s0" --series "joint=$runs/joint/${t}_s0,$runs/joint/${t}_s1,$runs/joint/${t}_s2" \
    --out "$out/joint_$t.svg" 2>/dev/null > "$out/joint_$t.md"
done

# Deterministic evaluation: snapshot selection on seeds 1000..1009, report on seeds 0..29.
python3 "$root/scripts/paper_eval.py" "$runs" "$out" "$bench" > /dev/null

# Fig. 9/10: foot end points (world and hip frames) and the terrain profile on planks, learned
# (the shipped planks policy) against the open-loop trot, from the evaluation start noise of seed 0
# (the first report seed) and of seed 4 (the first report seed on which the learned policy passes
# and the trot does not; chosen for illustration, see README).
for s in 0 4; do
  mkdir -p "$out/gait/seed$s"
  "$bench" gait --terrain planks --seed $s --out "$out/gait/seed$s" \
    trot=trot learned=models/policies/planks/policy.json 2>/dev/null | grep -v "^/\|^reports/" > "$out/gait/seed$s/summary.txt"
  rm -f "$out"/gait/seed$s/*.csv
done
