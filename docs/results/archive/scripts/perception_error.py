"""The task state's error against the truth in PlugClear: the plug, the hole and their difference.

    python docs/results/archive/scripts/perception_error.py [--seeds 50] [--above 0.015]

Per seed: reset, put the plug ``--above`` m above the hole centre at rest, hold the arm for one
tick, and compare ``obs["task_state"]`` with the noiseless task state of the same tick
(``Task.task_state``). Prints, per axis (m), the std over seeds of the plug position's error,
the hole estimate's error and the plug-to-hole error (plug minus hole, estimated minus true):
what a scripted operator reading only the task state has to align within the 0.5 mm clearance.
The figures of docs/envs.md's camera model (the plug-to-hole error).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import mujoco
import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym.envs.registry import PLUG_CLEAR


def errors(seeds: int, above: float) -> dict[str, np.ndarray]:
    """The (seeds, 3) errors of the plug, the hole and plug minus hole."""
    env = gym.make(PLUG_CLEAR)
    u = env.unwrapped
    rows: dict[str, list[np.ndarray]] = {"plug": [], "hole": [], "plug - hole": []}
    for seed in range(seeds):
        _, info = env.reset(seed=seed)
        assert u.record is not None
        q, hole = u.task.plug_qpos, u.task.hole_centre(u.record)
        u.data.qpos[q.start : q.start + 3] = hole + np.array([0.0, 0.0, above])
        u.data.qvel[:] = 0.0
        mujoco.mj_forward(u.model, u.data)
        obs, *_ = env.step(info["command"])
        est, true = obs["task_state"], u.task.task_state(u.data, u.record)
        rows["plug"].append(est[:3] - true[:3])
        rows["hole"].append(est[7:10] - true[7:10])
        rows["plug - hole"].append((est[:3] - est[7:10]) - (true[:3] - true[7:10]))
    return {k: np.array(v) for k, v in rows.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--above", type=float, default=0.015)
    args = parser.parse_args()
    print(f"{PLUG_CLEAR}: task-state error std over {args.seeds} seeds (mm), x y z")
    for name, e in errors(args.seeds, args.above).items():
        std = 1e3 * e.std(axis=0)
        print(f"{name:>12} " + " ".join(f"{v:6.3f}" for v in std))


if __name__ == "__main__":
    main()
