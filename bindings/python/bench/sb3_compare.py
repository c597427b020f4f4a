"""SB3 PPO at the authors' settings (Stable-Baselines3's defaults, ``MlpPolicy``, one core) on
our Gymnasium env against SB3 on the env written the authors' way in Python (``authors_env.py``:
mapping and IK in Python every physics step, MuJoCo through its Python bindings, on our generated
MJCF), RL steps per second side by side in one run (interleaved, medians).

    RAT_PYTHON_SB3=1 scripts/setup-venv.sh     # once: torch and SB3
    .venv/bin/python bindings/python/bench/sb3_compare.py [--steps 4096] [--reps 2] [--terrain planks]
        [--native target/release/librat_locomotion_native.so]

Wall time, and process CPU time (one torch thread, the env on the same thread: robust on a shared
machine). Each run trains ``--steps`` RL steps (SB3's n_steps = 2048 per update, so 4096 are two rollouts
and two updates of 10 epochs); its wall time includes collection and updates, as in training.
Reference: the authors' setup trains at about 62 RL steps/s on one core.
"""

import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from overhead import load_package  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=4096)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--terrain", default="planks")
    ap.add_argument("--native", default=None)
    args = ap.parse_args()
    rl = load_package(args.native)
    import gymnasium
    import torch
    from stable_baselines3 import PPO

    from authors_env import AuthorsWayEnv

    torch.set_num_threads(1)
    makers = {
        "ours, mujoco": lambda: gymnasium.make("RatLocomotion-v0", engine="mujoco", terrain=args.terrain, action_scale="authors"),
        "ours, rapier": lambda: gymnasium.make("RatLocomotion-v0", engine="rapier", terrain=args.terrain, action_scale="authors"),
        "authors' way (Python IK, mujoco)": lambda: AuthorsWayEnv(args.terrain),
    }
    rates: dict[str, list[float]] = {k: [] for k in makers}
    cpu_rates: dict[str, list[float]] = {k: [] for k in makers}
    for rep in range(args.reps):
        for name, make in makers.items():
            env = make()
            model = PPO("MlpPolicy", env, seed=rep, device="cpu", verbose=0)
            t0, c0 = time.perf_counter(), time.process_time()
            model.learn(total_timesteps=args.steps)
            rates[name].append(args.steps / (time.perf_counter() - t0))
            cpu_rates[name].append(args.steps / (time.process_time() - c0))
    build = os.path.basename(args.native) if args.native else "installed (dev profile)"
    print(f"SB3 PPO defaults, {args.steps} RL steps x {args.reps} reps on {args.terrain}, one torch thread, build: {build}")
    print(f"{'env':<34} {'RL steps/s (wall)':>18} {'per CPU second':>15}")
    for name, r in rates.items():
        print(f"{name:<34} {statistics.median(r):>18.1f} {statistics.median(cpu_rates[name]):>15.1f}")
    print(f"{'authors (paper setup, reference)':<34} {62:>18.1f}")


if __name__ == "__main__":
    main()
