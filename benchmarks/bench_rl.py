"""SB3 throughput: the vector env (``ec2c_gym.rl.make_vec_env``) against SB3's own VecEnvs.

Each backend runs the same task through the same interfaces (relative command, flattened
``state`` and ``task_state``, ``VecMonitor``), first stepping random actions (the VecEnv
alone), then training PPO with this project's defaults (``ec2c_gym.rl.train.ALGO_DEFAULTS``)
for the same number of steps. All figures come from one run, so the ratios compare like with
like. ``SubprocVecEnv`` runs one process per environment (the machine's cores are shared by
all of them); ``DummyVecEnv`` steps the single envs in a Python loop.

    python benchmarks/bench_rl.py --env EC2C-PlugClear-v8 --n-envs 8 16 --steps 20000
"""

from __future__ import annotations

import argparse
import copy
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

import ec2c_gym  # noqa: F401 - registers the ids
from ec2c_gym.rl import RelativeCommand, select_observation
from ec2c_gym.rl.sb3 import make_vec_env
from ec2c_gym.rl.train import ALGO_DEFAULTS


def _single(env_id: str, limit: int):
    def make():
        return select_observation(
            RelativeCommand(gym.make(env_id, max_episode_steps=limit)), flat=True
        )

    return make


def make_backend(name: str, env_id: str, n: int, limit: int):
    if name == "vector":
        return make_vec_env(env_id, n, seed=0, flatten_obs=True, max_episode_steps=limit)
    fns = [_single(env_id, limit) for _ in range(n)]
    venv = SubprocVecEnv(fns) if name == "subproc" else DummyVecEnv(fns)
    venv.seed(0)
    return VecMonitor(venv)


def step_rate(venv, steps: int) -> float:
    venv.reset()
    rng = np.random.default_rng(0)
    n = venv.num_envs
    actions = rng.uniform(-1, 1, (steps // n + 1, n, 7)).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)
    return len(actions) * n / (time.perf_counter() - t0)


def ppo_rate(venv, steps: int) -> float:
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", **copy.deepcopy(ALGO_DEFAULTS["ppo"]))
    t0 = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="EC2C-PlugClear-v8")
    parser.add_argument("--n-envs", type=int, nargs="+", default=[8, 16])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--episode-steps", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"{args.env}, episodes of {args.episode_steps} steps, {args.steps} steps per cell")
    print(f"{'N':>3} {'backend':>8} {'step/s':>9} {'PPO step/s':>11} {'step x':>7} {'PPO x':>6}")
    for n in args.n_envs:
        rates = {}
        for name in ("vector", "subproc", "dummy"):
            venv = make_backend(name, args.env, n, args.episode_steps)
            rates[name] = (step_rate(venv, args.steps), ppo_rate(venv, args.steps))
            venv.close()
        base = rates["vector"]
        for name, (s, p) in rates.items():
            print(f"{n:3d} {name:>8} {s:9.0f} {p:11.0f} {base[0] / s:7.2f} {base[1] / p:6.2f}")
    print("step x, PPO x: the vector env's rate over the backend's (1.00 for itself)")


if __name__ == "__main__":
    main()
