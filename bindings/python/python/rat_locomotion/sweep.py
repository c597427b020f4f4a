"""Sweeps on Ray: ``python -m rat_locomotion.sweep train|transfer|attribute ...``.

The job list becomes Ray tasks, one per cell (training: seed x terrain x engine; transfer: engine
x terrain, every policy), each writing its own output (``OUT/cells/...``). A task that dies with
its worker is retried (``--max-retries``); a finished cell (its result file present and valid) is
skipped, so an interrupted sweep resumes where it stopped. The results are gathered into the files
the CLI writes: ``rat-bench transfer``'s report (rat-eval's metrics and rendering, through the
extension) and, for training, each cell's ``rat-bench train`` files plus ``OUT/sweep.json``.

Ray: ``--address auto`` (or ``RAY_ADDRESS``) joins a running cluster (``ray start --head`` on one
machine, ``ray start --address HEAD:6379`` on the others); without it a local Ray starts on this
machine (``--num-cpus``, default all). The package must be installed on every node.

    python -m rat_locomotion.sweep transfer --engines rapier,mujoco --terrains flat,planks \\
        --policies models/policies --episodes 10 --out runs/transfer-sweep
    python -m rat_locomotion.sweep train --engines rapier --terrains flat,planks --seeds 0,1,2 \\
        --rl-steps 200000 --out runs/train-sweep

``attribute`` runs ``rat-bench attribute`` per cell: every policy x engine pair (``--pairs
mujoco:rapier,mujoco:pybullet``) x terrain, each into ``OUT/cells/<policy>/<from>-<to>-<terrain>/``
(the CLI's attribution.md, .json, waterfall.svg), gathered into ``OUT/sweep.json``:

    python -m rat_locomotion.sweep attribute --pairs mujoco:rapier --terrains flat \\
        --policies trot,models/policies/flat/policy.json --episodes 10 --out runs/attribute-sweep
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from . import _native
from .library import attribute, transfer_args


@dataclass
class Cell:
    """One task of a sweep: a name (``engine/terrain`` or ``engine/terrain/sN``), its output
    (a file or directory under the sweep's ``cells/``) and the keyword arguments of its function."""

    name: str
    out: str
    kwargs: dict[str, Any] = field(default_factory=dict)


def _write_json(path: str, value: Any) -> None:
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w") as f:
        json.dump(value, f, indent=1, sort_keys=True)
    os.replace(tmp, path)


# ---- cell functions (run in Ray workers) ---------------------------------------------------------

def transfer_cell(cell: Cell) -> dict[str, Any]:
    """Runs one transfer cell; its episodes go to ``cell.out`` (a JSON file)."""
    _mark_running(cell)
    a = cell.kwargs
    n = _native.transfer_cell(cell.out, a["args"], a["engine"], a["terrain"])
    return {"cell": cell.name, "episodes": n}


def transfer_done(cell: Cell) -> bool:
    a = cell.kwargs
    return os.path.isfile(cell.out) and _native.transfer_cell_valid(
        cell.out, a["args"], a["engine"], a["terrain"]
    )


def train_cell(cell: Cell) -> dict[str, Any]:
    """Runs one training cell into the directory ``cell.out`` (resuming a checkpoint a killed
    attempt left); writes ``result.json`` (the ``rat-bench train --json`` summary) last."""
    from .library import train

    _mark_running(cell)
    a = dict(cell.kwargs)
    resume = os.path.isfile(os.path.join(cell.out, "checkpoint.json"))
    summary = train(out=cell.out, resume=resume, **a)
    _write_json(os.path.join(cell.out, "result.json"), {"cell": cell.name, "summary": summary})
    return {"cell": cell.name, "rl_steps": summary["rl_steps"]}


def train_done(cell: Cell) -> bool:
    try:
        with open(os.path.join(cell.out, "result.json")) as f:
            r = json.load(f)
        return (
            r["cell"] == cell.name
            and r["summary"]["rl_steps"] >= cell.kwargs["rl_steps"]
            and os.path.isfile(os.path.join(cell.out, "policy.json"))
        )
    except (OSError, ValueError, KeyError, TypeError):
        return False


def attribute_cell(cell: Cell) -> dict[str, Any]:
    """Runs one attribution into the directory ``cell.out``; ``attribution.json`` is written
    last (atomically), so its presence marks the cell finished."""
    _mark_running(cell)
    report = attribute(out=cell.out, **cell.kwargs)
    return {"cell": cell.name, "evaluations": report["attribution"]["evaluations"]}


def attribute_done(cell: Cell) -> bool:
    try:
        with open(os.path.join(cell.out, "attribution.json")) as f:
            a = json.load(f)["attribution"]
        return a["episodes"] == cell.kwargs["episodes"] and a["terrain"] == os.path.splitext(
            os.path.basename(cell.kwargs["terrain"]))[0]
    except (OSError, ValueError, KeyError, TypeError):
        return False


def _mark_running(cell: Cell) -> None:
    """Leaves ``<out>.pid`` with this worker's pid (progress, and the killed-worker test)."""
    parent = os.path.dirname(cell.out.rstrip("/"))
    os.makedirs(parent, exist_ok=True)
    with open(cell.out.rstrip("/") + ".pid", "w") as f:
        f.write(str(os.getpid()))


# ---- the generic runner -------------------------------------------------------------------------

def run_cells(
    cells: list[Cell],
    fn: Callable[[Cell], dict[str, Any]],
    done: Callable[[Cell], bool],
    max_retries: int = 3,
    log: Callable[[str], None] = print,
) -> list[str]:
    """Runs ``fn`` on every cell not ``done`` as Ray tasks (Ray must be initialised), printing
    progress; returns the names of the cells skipped as finished."""
    import ray

    skipped = [c.name for c in cells if done(c)]
    todo = [c for c in cells if c.name not in skipped]
    total = len(cells)
    log(f"sweep: {total} cells, {len(skipped)} finished before, {len(todo)} to run")
    task = ray.remote(max_retries=max_retries)(fn)
    t0 = time.time()
    pending = {task.remote(c): c for c in todo}
    finished = len(skipped)
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            c = pending.pop(ref)
            ray.get(ref)  # raises if the cell failed for good
            finished += 1
            log(f"sweep: [{finished}/{total}] {c.name} done ({time.time() - t0:.1f} s)")
    return skipped


def init_ray(address: str | None, num_cpus: int | None) -> None:
    import ray

    if ray.is_initialized():
        return
    address = address or os.environ.get("RAY_ADDRESS")
    if address and address != "local":
        ray.init(address=address)
    else:
        ray.init(address="local", num_cpus=num_cpus, include_dashboard=False,
                 _node_ip_address="127.0.0.1")


# ---- the sweeps ---------------------------------------------------------------------------------

def transfer_sweep(out: str, engines: list[str], terrains: list[str], policies: list[str] | None,
                   episodes: int, no_trot: bool = False, threads: int = 1, robot: str | None = None,
                   env: str | None = None, max_retries: int = 3,
                   log: Callable[[str], None] = print) -> dict[str, Any]:
    """The transfer report as one Ray task per engine x terrain cell; writes ``rat-bench
    transfer``'s files into ``out`` and returns the report."""
    args = transfer_args(engines, terrains, policies, episodes, threads, no_trot, robot, env)
    cells_dir = os.path.join(out, "cells")
    os.makedirs(cells_dir, exist_ok=True)
    cells = [
        Cell(f"{e}/{t}", os.path.join(cells_dir, f"{e}-{os.path.basename(t)}.json"),
             {"args": args, "engine": e, "terrain": t})
        for e in engines for t in terrains
    ]
    run_cells(cells, transfer_cell, transfer_done, max_retries, log)
    report = json.loads(_native.transfer_gather(out, args, {c.name: c.out for c in cells}))
    log(f"sweep: transfer report written to {out}")
    return report


def train_sweep(out: str, engines: list[str], terrains: list[str], seeds: list[int], rl_steps: int,
                envs: int = 1, config: str | None = None, robot: str | None = None,
                env: str | None = None, max_retries: int = 3,
                log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """One ``rat-bench train`` run per seed x terrain x engine cell as Ray tasks, each in
    ``out/cells/<engine>-<terrain>-s<seed>/``; writes ``out/sweep.json`` (every summary)."""
    cells = [
        Cell(f"{e}/{t}/s{s}", os.path.join(out, "cells", f"{e}-{os.path.basename(t)}-s{s}"),
             {"engine": e, "terrain": t, "seed": s, "rl_steps": rl_steps, "envs": envs,
              "config": config, "robot": robot, "env": env})
        for s in seeds for t in terrains for e in engines
    ]
    run_cells(cells, train_cell, train_done, max_retries, log)
    summaries = []
    for c in cells:
        with open(os.path.join(c.out, "result.json")) as f:
            summaries.append(json.load(f)["summary"])
    _write_json(os.path.join(out, "sweep.json"), summaries)
    log(f"sweep: {len(summaries)} training runs in {out} (summaries in sweep.json)")
    return summaries


def attribute_sweep(out: str, pairs: list[tuple[str, str]], terrains: list[str],
                    policies: list[str], episodes: int, threads: int = 1,
                    factors: list[str] | None = None, robot: str | None = None,
                    env: str | None = None, rl_steps: int | None = None, max_retries: int = 3,
                    log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """One ``rat-bench attribute`` per policy x engine pair x terrain as Ray tasks; writes
    ``out/sweep.json`` (each cell's factors, shares and gap)."""
    def slug(p: str) -> str:
        return "trot" if p == "trot" else os.path.basename(os.path.dirname(os.path.abspath(p)))

    cells = [
        Cell(f"{slug(p)}/{a}-{b}/{os.path.basename(t)}",
             os.path.join(out, "cells", slug(p), f"{a}-{b}-{os.path.basename(t)}"),
             {"policy": p, "from_engine": a, "to_engine": b, "terrain": t, "episodes": episodes,
              "threads": threads, "factors": factors, "robot": robot, "env": env,
              "rl_steps": rl_steps})
        for p in policies for (a, b) in pairs for t in terrains
    ]
    run_cells(cells, attribute_cell, attribute_done, max_retries, log)
    rows = []
    for c in cells:
        with open(os.path.join(c.out, "attribution.json")) as f:
            a = json.load(f)["attribution"]
        rows.append({"cell": c.name, "gap": a["gap"], "shares": a["shares"],
                     "source": a["source"]["mean_distance_m"],
                     "target": a["target"]["mean_distance_m"]})
    _write_json(os.path.join(out, "sweep.json"), rows)
    log(f"sweep: {len(rows)} attributions in {out} (shares in sweep.json)")
    return rows


def _pairs(s: str) -> list[tuple[str, str]]:
    out = []
    for p in _list(s):
        a, sep, b = p.partition(":")
        if not sep or not a or not b:
            raise SystemExit(f"sweep: --pairs takes FROM:TO engine pairs, got `{p}`")
        out.append((a, b))
    return out


def _list(s: str) -> list[str]:
    return [x.strip() for x in s.split(",") if x.strip()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rat_locomotion.sweep", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--address", default=None, help="Ray cluster address (default: $RAY_ADDRESS, else a local Ray)")
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of a local Ray")
    ap.add_argument("--max-retries", type=int, default=3, help="retries of a task whose worker died")
    sub = ap.add_subparsers(dest="command", required=True)
    for name in ("train", "transfer", "attribute"):
        p = sub.add_parser(name)
        p.add_argument("--engines", default="rapier")
        p.add_argument("--terrains", default="flat")
        p.add_argument("--out", required=True)
        p.add_argument("--robot", default=None)
        p.add_argument("--env", default=None)
        if name == "train":
            p.add_argument("--seeds", default="0")
            p.add_argument("--rl-steps", type=int, required=True)
            p.add_argument("--envs", type=int, default=1)
            p.add_argument("--config", default=None)
        if name == "transfer":
            p.add_argument("--policies", default=None, help="policy files or directories, comma-separated")
            p.add_argument("--episodes", type=int, default=10)
            p.add_argument("--no-trot", action="store_true")
            p.add_argument("--threads", type=int, default=1)
        if name == "attribute":
            p.add_argument("--pairs", required=True, help="FROM:TO engine pairs, comma-separated")
            p.add_argument("--policies", default="trot", help="`trot` and policy files, comma-separated")
            p.add_argument("--episodes", type=int, default=10)
            p.add_argument("--factors", default=None, help="factors, comma-separated (default: every one that differs)")
            p.add_argument("--threads", type=int, default=1)
            p.add_argument("--rl-steps", type=int, default=None)
    a = ap.parse_args(argv)
    init_ray(a.address, a.num_cpus)
    if a.command == "attribute":
        attribute_sweep(a.out, _pairs(a.pairs), _list(a.terrains), _list(a.policies), a.episodes,
                        a.threads, _list(a.factors) if a.factors else None, a.robot, a.env,
                        a.rl_steps, a.max_retries)
    elif a.command == "transfer":
        transfer_sweep(a.out, _list(a.engines), _list(a.terrains),
                       _list(a.policies) if a.policies else None, a.episodes, a.no_trot,
                       a.threads, a.robot, a.env, a.max_retries)
    else:
        train_sweep(a.out, _list(a.engines), _list(a.terrains), [int(s) for s in _list(a.seeds)],
                    a.rl_steps, a.envs, a.config, a.robot, a.env, a.max_retries)
    return 0


if __name__ == "__main__":
    sys.exit(main())
