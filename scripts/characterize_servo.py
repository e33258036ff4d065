"""The servo's measured behaviour: free-space step response, gravity sag, the velocity limit.

Prints, on EC2C-PlugClear at its home pose with the default controller: the time to 90 % of a
5 cm step along X, Y and Z (the command delay included); the vertical sag (C - E) at rest
without and with a 500 g payload; and a 20 cm step along X, where the joint velocity limits
(4-5 rad/s) decide: its 90 % time and the fastest joint during it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)

ENV = "EC2C-PlugClear-v7"


def _settle(env, command, seconds):
    info = None
    for _ in range(round(seconds / env.unwrapped.control_dt)):
        _, _, _, _, info = env.step(command)
    return info


def step_response(axis: int, size: float) -> tuple[float, float]:
    """Seconds to 90 % of a ``size`` step along ``axis``, and the fastest joint (rad/s)."""
    env = gym.make(ENV)
    u = env.unwrapped
    _, info = env.reset(seed=0)
    command = info["command"].copy()
    start = _settle(env, command, 1.0)["execution"][axis]
    target = command.copy()
    target[axis] += size
    dofs = [int(u.model.jnt_dofadr[u.model.joint(f"joint{j}").id]) for j in range(1, 7)]
    rise, fastest = None, 0.0
    for t in range(120):
        _, _, _, _, info = env.step(target)
        fastest = max(fastest, float(np.abs(u.data.qvel[dofs]).max()))
        if rise is None and (info["execution"][axis] - start) >= 0.9 * size:
            rise = (t + 1) * u.control_dt
    return (rise if rise is not None else float("nan")), fastest


def sag(payload: float) -> float:
    env = gym.make(ENV, payload_mass=payload)
    _, info = env.reset(seed=0)
    return float(_settle(env, info["command"].copy(), 2.0)["mismatch"][2])


def main() -> None:
    for axis, name in enumerate("XYZ"):
        rise, fastest = step_response(axis, 0.05)
        print(f"5 cm step {name}: 90 % in {rise * 1000:.0f} ms, fastest joint {fastest:.2f} rad/s")
    rise, fastest = step_response(0, 0.20)
    print(f"20 cm step X: 90 % in {rise * 1000:.0f} ms, fastest joint {fastest:.2f} rad/s")
    print(f"sag at home: {sag(0.0) * 1000:.1f} mm, with 500 g payload {sag(0.5) * 1000:.1f} mm")


if __name__ == "__main__":
    main()
