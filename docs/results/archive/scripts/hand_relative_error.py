"""How much of a camera's calibration error the hands cancel: the object's estimate, raw and
perceived (``Task.perceived``), at the reset and once the hand is near it.

    python docs/results/archive/scripts/hand_relative_error.py [--seeds 50] [--near 0.05]

For every id, per seed: the privileged scripted operator drives the episode; the error of the
first task-state point (every task's object: the plug, box, body, cube or object) against the
noiseless task state of the same tick is taken at the reset and at the first tick when the
true TCP of an arm is within ``--near`` m of the object (Wipe's first point is the body's
centre, under the top the pad wipes: never that near). Prints the mean error norm (mm) of the
raw estimate (``obs["task_state"]``) and of the perceived one in both places. The figures of
the v6 task state (CHANGELOG, docs/envs.md).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym.envs.registry import REGISTRY
from ec2c_gym.operators import make_operator
from ec2c_gym.robot.config import CONTROL_DT_S


def _errors(u, obs: dict) -> tuple[float, float]:
    """The raw and perceived error norms (m) of the first task-state point of ``obs``."""
    true = u.task.task_state(u.data, u.record)[:3]
    raw = np.linalg.norm(obs["task_state"][:3] - true)
    return float(raw), float(np.linalg.norm(u.task.perceived(obs)[:3] - true))


def errors(env_id: str, seeds: int, near: float) -> np.ndarray:
    """(seeds, 4): raw and perceived error norms (m) at the reset, then near the hand (NaN
    where the hand never came near)."""
    env = gym.make(env_id)
    u = env.unwrapped
    out = np.full((seeds, 4), np.nan)
    for seed in range(seeds):
        obs, info = env.reset(seed=seed)
        operator = make_operator(env_id)
        operator.reset(env, obs, info)
        out[seed, :2] = _errors(u, obs)
        for _ in range(round(u.task.episode_s / CONTROL_DT_S)):
            true = u.task.task_state(u.data, u.record)
            tcp = u.data.site_xpos[[arm.tcp_site for arm in u.arms]]
            if np.linalg.norm(tcp - true[:3], axis=1).min() < near:
                out[seed, 2:] = _errors(u, obs)
                break
            obs, _, terminated, truncated, info = env.step(operator(obs, info))
            if terminated or truncated:
                break
    env.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--near", type=float, default=0.05)
    args = parser.parse_args()
    print(f"object estimate error norm, mean over {args.seeds} seeds (mm): raw / perceived")
    print(f"{'id':>22}  {'at the reset':>15}  {'hand within ' + str(args.near) + ' m':>22}")
    for env_id in REGISTRY:
        e = 1e3 * errors(env_id, args.seeds, args.near)
        reached = int(np.isfinite(e[:, 2]).sum())
        at_reset = f"{e[:, 0].mean():5.2f} / {e[:, 1].mean():5.2f}"
        if reached:
            close = f"{np.nanmean(e[:, 2]):5.2f} / {np.nanmean(e[:, 3]):5.2f} ({reached} seeds)"
        else:
            close = "never near"
        print(f"{env_id:>22}  {at_reset:>15}  {close:>22}")


if __name__ == "__main__":
    main()
