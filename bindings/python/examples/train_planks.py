"""SB3 PPO at the authors' settings (Stable-Baselines3's defaults, ``MlpPolicy``) on the planks
terrain, on the Rust env through Gymnasium, acting in [-1, 1] as their agents do.

    RAT_PYTHON_SB3=1 scripts/setup-venv.sh        # once: torch and SB3
    .venv/bin/python bindings/python/examples/train_planks.py --engine mujoco --steps 1000000

Writes ``--out``/ppo_planks.zip and prints the deterministic return of a few episodes.
"""

import argparse
import os

import gymnasium
import numpy as np
import torch
from stable_baselines3 import PPO

import rat_locomotion  # noqa: F401  (registers RatLocomotion-v0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--engine", default="mujoco")
    ap.add_argument("--steps", type=int, default=1_000_000, help="RL steps (time clusters)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/sb3-planks")
    args = ap.parse_args()
    torch.set_num_threads(1)  # the authors' setup: one core
    env = gymnasium.make("RatLocomotion-v0", engine=args.engine, terrain="planks",
                         action_scale="authors", seed=args.seed)
    model = PPO("MlpPolicy", env, seed=args.seed, device="cpu", verbose=1)
    model.learn(total_timesteps=args.steps)
    os.makedirs(args.out, exist_ok=True)
    model.save(os.path.join(args.out, "ppo_planks"))
    returns = []
    for s in range(3):
        obs, _ = env.reset(seed=1000 + s)
        done, total = False, 0.0
        while not done:
            a, _ = model.predict(obs, deterministic=True)
            obs, r, te, tr, info = env.step(a)
            total += r
            done = te or tr
        returns.append(total)
        print(f"seed {1000 + s}: return {total:.2f}, distance {info['distance_m']:.3f} m, passed {info['passed']}")
    print(f"mean return {np.mean(returns):.2f}")


if __name__ == "__main__":
    main()
