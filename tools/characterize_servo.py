"""The servo's measured behaviour: free-space step response, gravity sag, the velocity limit.

Prints, on EC2C-PlugClear at its home pose with the default controller: the time to 90 % of a
5 cm step along X, Y and Z (the command delay included); the vertical sag (C - E) at rest
without and with a 500 g payload; and a 20 cm step along X, where the joint velocity limits
(4-5 rad/s) decide: its 90 % time and the fastest joint during it.

Table 2 describes the nominal servo, so the default is ``--contact-variation 0``; with a value
above 0 each figure is printed as the range over ``--seeds`` episodes, whose servo gain and
gravity compensation are drawn per arm (docs/hidden.md).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)

ENV = "EC2C-PlugClear-v8"


def _settle(env, command, seconds):
    info = None
    for _ in range(round(seconds / env.unwrapped.control_dt)):
        _, _, _, _, info = env.step(command)
    return info


def step_response(axis: int, size: float, variation: float, seed: int) -> tuple[float, float]:
    """Seconds to 90 % of a ``size`` step along ``axis``, and the fastest joint (rad/s)."""
    env = gym.make(ENV, contact_variation=variation)
    u = env.unwrapped
    _, info = env.reset(seed=seed)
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


def sag(payload: float, variation: float, seed: int) -> float:
    env = gym.make(ENV, payload_mass=payload, contact_variation=variation)
    _, info = env.reset(seed=seed)
    return float(_settle(env, info["command"].copy(), 2.0)["mismatch"][2])


def _span(values: list[float], scale: float, fmt: str) -> str:
    low, high = min(values) * scale, max(values) * scale
    return f"{low:{fmt}}" if np.isclose(low, high) else f"{low:{fmt}}..{high:{fmt}}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--contact-variation", type=float, default=0.0)
    parser.add_argument("--seeds", type=int, default=1, help="episodes (seeds 0..N-1)")
    args = parser.parse_args()
    seeds = range(args.seeds)
    v = args.contact_variation
    steps = [(f"5 cm step {name}", axis, 0.05) for axis, name in enumerate("XYZ")]
    for label, axis, size in [*steps, ("20 cm step X", 0, 0.20)]:
        runs = [step_response(axis, size, v, seed) for seed in seeds]
        rise = _span([r for r, _ in runs], 1000, ".0f")
        fastest = _span([f for _, f in runs], 1, ".2f")
        print(f"{label}: 90 % in {rise} ms, fastest joint {fastest} rad/s")
    free = _span([sag(0.0, v, seed) for seed in seeds], 1000, ".1f")
    loaded = _span([sag(0.5, v, seed) for seed in seeds], 1000, ".1f")
    print(f"sag at home: {free} mm, with 500 g payload {loaded} mm")


if __name__ == "__main__":
    main()
