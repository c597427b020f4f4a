"""Python step overhead over the Rust env step, and the vector env's scaling, side by side in one
run (interleaved repetitions, medians).

    .venv/bin/python bindings/python/bench/overhead.py [--engine rapier] [--terrain planks]
        [--steps 400] [--reps 5] [--native target/release/librat_locomotion_native.so]

Wall time, and the thread CPU time of the stepping thread (robust on a shared machine: it counts
only this thread's work). Rows (RL steps of the hierarchical space: one time cluster each, constant action, resets on
episode ends included):
  rust        the env stepped in a Rust loop (`_native.time_rust_steps`), no Python per step;
  python      `RatLocomotionEnv.step` from a Python loop (numpy in and out, info dict);
  gym.make    the same through `gymnasium.make` (its checker and order-enforcing wrappers);
  vector x1   `RatLocomotionVectorEnv(1)`;   vector x2   `RatLocomotionVectorEnv(2)` (RL steps of
  both envs per second of wall time).
`--native` runs another build of the extension (e.g. the release build) in a temporary copy of
the package.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def load_package(native: str | None):
    if native:
        d = tempfile.mkdtemp(prefix="rat-bench-")
        pkg = os.path.join(d, "rat_locomotion")
        shutil.copytree(os.path.join(HERE, "..", "python", "rat_locomotion"), pkg)
        import sysconfig

        shutil.copy(native, os.path.join(pkg, "_native" + sysconfig.get_config_var("EXT_SUFFIX")))
        worker = os.path.join(os.path.dirname(os.path.abspath(native)), "rat-pybullet-worker")
        if os.path.isfile(worker):
            shutil.copy(worker, os.path.join(pkg, "rat-pybullet-worker"))
        # The extension finds libmujoco through its RUNPATH $ORIGIN/../mujoco: the venv's wheel.
        import importlib.util

        mj = os.path.dirname(importlib.util.find_spec("mujoco").origin)
        os.symlink(mj, os.path.join(d, "mujoco"))
        sys.path.insert(0, d)
    import rat_locomotion

    return rat_locomotion


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--engine", default="rapier")
    ap.add_argument("--terrain", default="planks")
    ap.add_argument("--steps", type=int, default=400, help="RL steps per repetition")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--native", default=None, help="path of another build of the extension (.so)")
    args = ap.parse_args()
    rl = load_package(args.native)
    import gymnasium
    import numpy as np

    action = np.ones(4)
    n = args.steps

    def py_loop(env) -> tuple[float, float]:
        env.reset(seed=0)
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(n):
            _, _, te, tr, _ = env.step(action)
            if te or tr:
                env.reset()
        return time.perf_counter() - t0, time.thread_time() - c0

    def rust_loop() -> tuple[float, float]:
        # The Rust loop runs on this thread (GIL released): its thread CPU time is the steps'.
        c0 = time.thread_time()
        wall = rl._native.time_rust_steps(args.engine, args.terrain, 0, action, n)
        return wall, time.thread_time() - c0

    def vec_loop(v) -> float:
        v.reset(seed=0)
        acts = np.ones((v.num_envs, 4))
        t0 = time.perf_counter()
        for _ in range(n):
            v.step(acts)  # autoreset inside
        return time.perf_counter() - t0

    env = rl.RatLocomotionEnv(engine=args.engine, terrain=args.terrain)
    made = gymnasium.make("RatLocomotion-v0", engine=args.engine, terrain=args.terrain)
    v1 = rl.RatLocomotionVectorEnv(1, engine=args.engine, terrain=args.terrain)
    v2 = rl.RatLocomotionVectorEnv(2, engine=args.engine, terrain=args.terrain)
    rows: dict[str, list[float]] = {k: [] for k in ("rust", "python", "gym.make", "vector x1", "vector x2")}
    cpu: dict[str, list[float]] = {k: [] for k in ("rust", "python", "gym.make")}
    for _ in range(args.reps):
        for k, f in (("rust", rust_loop), ("python", lambda: py_loop(env)), ("gym.make", lambda: py_loop(made))):
            w, c = f()
            rows[k].append(w / n)
            cpu[k].append(c / n)
        rows["vector x1"].append(vec_loop(v1) / n)
        rows["vector x2"].append(vec_loop(v2) / (2 * n))
    med = {k: statistics.median(v) for k, v in rows.items()}
    mcpu = {k: statistics.median(v) for k, v in cpu.items()}
    build = os.path.basename(args.native) if args.native else "installed (dev profile)"
    print(f"engine {args.engine}, terrain {args.terrain}, {n} RL steps x {args.reps} reps, build: {build}")
    print(f"{'loop':<11} {'wall us/step':>13} {'RL steps/s':>11} {'vs rust':>8} {'CPU us/step':>12} {'vs rust':>8}")
    for k, s in med.items():
        c = f"{mcpu[k] * 1e6:>12.1f} {mcpu[k] / mcpu['rust']:>7.3f}x" if k in mcpu else ""
        print(f"{k:<11} {s * 1e6:>13.1f} {1 / s:>11.0f} {s / med['rust']:>7.3f}x {c}")
    over = med["python"] / med["rust"] - 1
    over_cpu = mcpu["python"] / mcpu["rust"] - 1
    print(f"Python step overhead over the Rust step: {over * 100:+.1f} % wall, {over_cpu * 100:+.1f} % thread CPU"
          f" ({(mcpu['python'] - mcpu['rust']) * 1e6:.1f} us per step; goal <= 10 %)")
    print(f"vector x2 / vector x1 throughput: {med['vector x1'] / med['vector x2']:.2f}x (goal >= 1.8x);"
          f" vector x2 / one python env: {med['python'] / med['vector x2']:.2f}x")


if __name__ == "__main__":
    main()
