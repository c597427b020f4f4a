#!/usr/bin/env python3
"""Snapshot selection and deterministic evaluation of the paper's training runs (reports/paper/).

Usage: scripts/paper_eval.py RUNS_DIR OUT_DIR [RAT_BENCH]

RUNS_DIR holds `hier/<terrain>_s<seed>/` training directories (`rat-bench train --snapshot-every`).
For each finished run (its `<terrain>_s<seed>.json` summary is written):

1. Selection: every snapshot and the final policy are evaluated deterministically on the
   *selection seeds* 1000..1009 (`rat-bench evaluate --first-seed 1000 --episodes 10`); the chosen
   checkpoint has the highest pass rate, ties broken by the larger mean distance, then by fewer RL
   steps.
2. Report: the chosen checkpoint, the final policy and the open-loop trot are evaluated on the
   *report seeds* 0..29 (`--episodes 30`), disjoint from the selection seeds, so the reported
   figures are not the ones the choice was made on.

Per terrain the shipped policy is the seed whose chosen checkpoint scored best on the selection
seeds (same order). Writes OUT_DIR/eval.json (everything) and OUT_DIR/eval.md (tables); the raw
`rat-bench evaluate --json` outputs are cached in RUNS_DIR/eval/.

PAPER_EVAL_ARGS (optional, split on spaces) is passed to every `rat-bench evaluate`, e.g. the
faithful twin's specs: `PAPER_EVAL_ARGS="--robot models/robot/rat-faithful.toml --env
models/env-faithful.toml"` (reports/paper-faithful/). EVAL_THREADS sets `--threads` (1).
"""
import glob
import json
import os
import re
import subprocess
import sys

SELECT_FIRST, SELECT_N = 1000, 10
REPORT_N = 30
THREADS = os.environ.get("EVAL_THREADS", "1")
EXTRA = os.environ.get("PAPER_EVAL_ARGS", "").split()


def evaluate(bench, terrain, args, cache, first_seed, episodes):
    if os.path.exists(cache):
        return json.load(open(cache))
    cmd = [bench, "evaluate", "--backend", "mujoco", "--terrain", terrain, "--episodes",
           str(episodes), "--first-seed", str(first_seed), "--threads", THREADS, "--json", *EXTRA, *args]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    rows = json.loads(out)
    json.dump(rows, open(cache, "w"))
    return rows


def key(r):
    return (r["pass_rate"], r["mean_distance_m"], -(r["trained_rl_steps"] or 0))


def brief(r):
    return {k: r[k] for k in ("policy", "trained_rl_steps", "pass_rate", "fall_rate",
                              "mean_distance_m", "std_distance_m", "mean_return",
                              "mean_crossing_s", "max_crossing_s")}


def checkpoints(d):
    """The run's snapshots and final policy: (RL steps, path), one per RL-step count."""
    files = sorted(glob.glob(os.path.join(d, "snapshots", "policy-*.json")))
    by_steps = {int(re.search(r"policy-(\d+)\.json$", f).group(1)): f for f in files}
    final = os.path.join(d, "policy.json")
    head = open(final).read(200000)
    steps = int(re.search(r'"rl_steps":\s*(\d+)', head[head.index('"trained"'):]).group(1))
    by_steps.setdefault(steps, final)
    return sorted(by_steps.items())


def main():
    runs, out = sys.argv[1], sys.argv[2]
    bench = sys.argv[3] if len(sys.argv) > 3 else "rat-bench"
    cache = os.path.join(runs, "eval")
    os.makedirs(cache, exist_ok=True)
    os.makedirs(out, exist_ok=True)
    result = {"selection_seeds": [SELECT_FIRST, SELECT_FIRST + SELECT_N - 1],
              "report_seeds": [0, REPORT_N - 1], "terrains": {}}
    for summary in sorted(glob.glob(os.path.join(runs, "hier", "*_s*.json"))):
        m = re.match(r"(.+)_s(\d+)\.json$", os.path.basename(summary))
        if not m or os.path.getsize(summary) == 0 or os.path.exists(summary + ".tmp"):
            continue  # not a run summary, or still training
        terrain, seed = m.group(1), int(m.group(2))
        d = summary[:-5]
        sel = [evaluate(bench, terrain, [f], f"{cache}/sel_{terrain}_s{seed}_{n}.json",
                        SELECT_FIRST, SELECT_N)[0] for n, f in checkpoints(d)]
        best = max(sel, key=key)
        final = max(sel, key=lambda r: r["trained_rl_steps"])
        rep = [evaluate(bench, terrain, [r["policy"]],
                        f"{cache}/rep_{terrain}_s{seed}_{r['trained_rl_steps']}.json", 0,
                        REPORT_N)[0] for r in (best, final)]
        t = result["terrains"].setdefault(terrain, {"runs": []})
        t["runs"].append({
            "seed": seed, "dir": d,
            "checkpoints": [brief(r) for r in sel],
            "chosen": brief(best),
            "chosen_report": brief(rep[0]),
            "final_report": brief(rep[1]),
            "train": json.load(open(summary)),
        })
    for terrain, t in result["terrains"].items():
        trot = evaluate(bench, terrain, ["trot"], f"{cache}/rep_{terrain}_trot.json", 0, REPORT_N)
        t["trot_report"] = brief(trot[0])
        trot = evaluate(bench, terrain, ["trot"], f"{cache}/sel_{terrain}_trot.json",
                        SELECT_FIRST, SELECT_N)
        t["trot_selection"] = brief(trot[0])
        ship = max(t["runs"], key=lambda r: key(r["chosen"]))
        t["shipped_seed"] = ship["seed"]
    json.dump(result, open(os.path.join(out, "eval.json"), "w"), indent=1)

    f = lambda v, p=2: "-" if v is None else f"{v:.{p}f}"
    lines = [
        "| terrain | seed | chosen checkpoint (RL steps) | selection pass | report pass | "
        "report fall | report distance (m) | crossing mean / max (s) | final pass | "
        "final distance (m) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for terrain in sorted(result["terrains"]):
        t = result["terrains"][terrain]
        for r in sorted(t["runs"], key=lambda r: r["seed"]):
            c, cr, fr = r["chosen"], r["chosen_report"], r["final_report"]
            lines.append(
                f"| {terrain} | {r['seed']}{' (shipped)' if r['seed'] == t['shipped_seed'] else ''}"
                f" | {c['trained_rl_steps']} | {f(c['pass_rate'])} | {f(cr['pass_rate'])} | "
                f"{f(cr['fall_rate'])} | {f(cr['mean_distance_m'])} +- {f(cr['std_distance_m'])} | "
                f"{f(cr['mean_crossing_s'])} / {f(cr['max_crossing_s'])} | "
                f"{f(fr['pass_rate'])} | {f(fr['mean_distance_m'])} |")
        tr = t["trot_report"]
        lines.append(
            f"| {terrain} | trot | - | {f(t['trot_selection']['pass_rate'])} | {f(tr['pass_rate'])} | {f(tr['fall_rate'])} | "
            f"{f(tr['mean_distance_m'])} +- {f(tr['std_distance_m'])} | "
            f"{f(tr['mean_crossing_s'])} / {f(tr['max_crossing_s'])} | - | - |")
    lines += ["", "Deterministic pass rate per checkpoint on the selection seeds "
              f"{SELECT_FIRST}..{SELECT_FIRST + SELECT_N - 1}:", ""]
    for terrain in sorted(result["terrains"]):
        for r in sorted(result["terrains"][terrain]["runs"], key=lambda r: r["seed"]):
            cps = " ".join(f"{c['trained_rl_steps'] // 1000}k:{c['pass_rate']:.1f}"
                           for c in r["checkpoints"])
            lines.append(f"- {terrain} seed {r['seed']}: {cps}")
    open(os.path.join(out, "eval.md"), "w").write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
