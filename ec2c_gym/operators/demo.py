"""The main job: every registered env rolled out with its scripted operator.

Prints each env's success rate and writes, per env, a plot of command vs execution (with the
mismatch and the contact force) and a short GIF from the overview camera into ``out_dir``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import imageio.v3 as iio
import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from ec2c_gym.envs.registry import REGISTRY
from ec2c_gym.operators.base import rollout
from ec2c_gym.operators.lookup import make_operator
from ec2c_gym.robot.constants import WRENCH_DIM

if TYPE_CHECKING:
    from ec2c_gym.envs.base import EC2CEnv


def plot_episode(ep, env_id: str, path: Path, dt: float) -> None:
    """Command, execution, mismatch and contact force of one episode (z axis and gripper), one
    column per arm."""
    matplotlib.use("Agg")  # here, not at import: importing leaves a session's backend alone
    t = np.arange(ep.steps) * dt
    c, e = np.array(ep.commands), np.array(ep.executions)
    mm, w = np.array(ep.mismatches), np.array(ep.wrenches)
    n_arms = c.shape[1] // 7
    fig, axes = plt.subplots(4, n_arms, figsize=(8 * n_arms, 9), sharex=True, squeeze=False)
    for a in range(n_arms):
        ax, p, f = axes[:, a], 7 * a, WRENCH_DIM * a
        ax[0].plot(t, c[:, p + 2], label="command z")
        ax[0].plot(t, e[:, p + 2], label="execution z")
        ax[0].set_ylabel("z (m)")
        ax[1].plot(t, c[:, p + 6] * 1000, label="command width")
        ax[1].plot(t, e[:, p + 6] * 1000, label="execution width")
        ax[1].set_ylabel("gripper (mm)")
        for i, name in enumerate("xyz"):
            ax[2].plot(t, mm[:, p + i] * 1000, label=f"mismatch {name}")
            ax[3].plot(t, w[:, f + i], label=f"F{name}")
        ax[2].set_ylabel("C - E (mm)")
        ax[3].set_ylabel("TCP force (N)")
        ax[3].set_xlabel("time (s)")
        if n_arms > 1:
            ax[0].set_title(f"arm {a}")
        for axis in ax:
            axis.legend(loc="upper right", fontsize=7)
            axis.grid(alpha=0.3)
    fig.suptitle(f"{env_id}, seed {ep.seed}: {'success' if ep.success else 'failure'}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run_demo(
    out_dir: Path, episodes: int = 5, video: bool = True, camera: str | None = None
) -> dict[str, float]:
    """Roll out every registered env; returns the success rate per id. The videos are from
    ``camera`` (None: each task's overview camera, ``Task.overview_camera``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rates: dict[str, float] = {}
    for env_id in REGISTRY:
        render: dict[str, Any] = {"render_mode": "rgb_array", "render_camera": camera}
        if not video:
            render = {}
        env = gym.make(env_id, render_size=(240, 320), **render)
        operator = make_operator(env_id)
        successes = 0
        for i in range(episodes):
            frames: list[np.ndarray] = []

            def grab(env_, obs, info, frames=frames):
                if len(frames) < 600 and env_.unwrapped.data.time * 20 >= len(frames):
                    frames.append(env_.render())

            on_step = grab if (video and i == 0) else None
            ep = rollout(env, operator, seed=i, on_step=on_step)
            successes += ep.success
            if i == 0:
                stem = env_id.replace("EC2C-", "").lower()
                dt = cast("EC2CEnv", env.unwrapped).control_dt
                plot_episode(ep, env_id, out_dir / f"{stem}.png", dt)
                if frames:
                    iio.imwrite(out_dir / f"{stem}.gif", np.stack(frames), duration=50, loop=0)
        env.close()
        rates[env_id] = successes / episodes
        print(f"{env_id:24s} success {successes}/{episodes}", flush=True)
    print(f"plots{' and videos' if video else ''} written to {out_dir.resolve()}")
    return rates
