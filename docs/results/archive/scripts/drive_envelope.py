"""The arm drives' velocity envelope under a saturated jump, swept over its knee and lag.

    python docs/results/archive/scripts/drive_envelope.py [--knee 0.5 1 2] [--lag 0.001 0.002 0.005]

For each (knee, lag) pair and each arm joint of EC2C-PlugClear (contacts off, seed 0): the
joint's target is jumped by 1 rad straight into ``ctrl`` (past the stack's rate limit, so the
drive saturates), the physics runs 0.5 s, and the script prints the joint's peak speed over its
velocity limit and the std of that ratio over steps 40-80 (while it runs at the limit: chatter).
The values ``arx_r5.xml`` ships (knee 1 rad/s, lag 1 ms) and the reason for them are in
docs/robot.md.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import mujoco
import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym.robot.arm import set_drive_envelope
from ec2c_gym.robot.constants import JOINT_VELOCITY_LIMITS_RAD_S


def jump(joint: int, knee: float, lag: float, steps: int = 240) -> tuple[float, float]:
    """Peak speed / limit and its std over steps 40-80, after a 1 rad target jump."""
    env = gym.make("EC2C-PlugClear-v8")
    u = env.unwrapped
    env.reset(seed=0)
    m, d = u.model, u.data
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    actuators = u.arms[0].arm_actuators
    set_drive_envelope(m, actuators, knee, lag)
    act = actuators[joint]
    dof = m.jnt_dofadr[m.actuator_trnid[act, 0]]
    d.ctrl[act] += 1.0 if d.ctrl[act] < 0 else -1.0
    ratio = np.empty(steps)
    for i in range(steps):
        mujoco.mj_step(m, d)
        ratio[i] = abs(d.qvel[dof]) / JOINT_VELOCITY_LIMITS_RAD_S[joint]
    return float(ratio.max()), float(ratio[40:80].std())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--knee", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    parser.add_argument("--lag", type=float, nargs="+", default=[0.001, 0.002, 0.005])
    args = parser.parse_args()
    if min(args.knee) <= 0 or min(args.lag) <= 0:
        parser.error("--knee and --lag must be positive")
    print("knee (rad/s)  lag (ms)  peak speed / limit, joints 1-6        chatter (std)")
    for knee in args.knee:
        for lag in args.lag:
            rows = [jump(j, knee, lag) for j in range(6)]
            peaks = " ".join(f"{p:4.2f}" for p, _ in rows)
            chatter = " ".join(f"{c:4.2f}" for _, c in rows)
            print(f"{knee:12.2f}  {lag * 1e3:8.1f}  {peaks}   {chatter}")


if __name__ == "__main__":
    main()
