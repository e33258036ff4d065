"""Heavy vs light: the vertical command-execution mismatch while lifting (the paper's Fig. 8).

Runs N seeded EC2C-ConveyorSort-v1 episodes with the scripted operator (the env draws each
box's mass), records ``info["mismatch"][2]`` (C - E in z) around the lift, prints the
distribution of its peak during the lift phase (lift and hold) for light and heavy boxes with two
separation measures (the gap between the lightest heavy peak and the heaviest light peak, and
the AUC: the fraction of heavy/light pairs where the heavy peak is the larger), and saves a plot:
the traces aligned at lift start (heavy red, light blue) beside a histogram of the peaks.

Usage: ``python scripts/mass_mismatch.py [--episodes 40] [--out mass_mismatch.png]``; any
further ``--speed``, ``--payload-mass``, ``--command-delay`` change the env's defaults.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym.teleop.conveyor import ConveyorOperator, lift_mismatch

BEFORE_S, AFTER_S = 0.5, 1.5


def auc(heavy: np.ndarray, light: np.ndarray) -> float:
    """P(heavy peak > light peak) over all pairs (ties count half)."""
    diff = heavy[:, None] - light[None, :]
    return float(((diff > 0).sum() + 0.5 * (diff == 0).sum()) / diff.size)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--out", type=Path, default=Path("mass_mismatch.png"))
    parser.add_argument("--speed", type=float, default=0.08, help="conveyor speed (m/s)")
    parser.add_argument("--payload-mass", type=float, default=0.0)
    parser.add_argument("--command-delay", type=float, default=0.03)
    args = parser.parse_args()

    env = gym.make(
        "EC2C-ConveyorSort-v1",
        conveyor_speed=args.speed,
        payload_mass=args.payload_mass,
        command_delay=args.command_delay,
    )
    dt = env.unwrapped.control_dt
    traces: dict[bool, list[np.ndarray]] = {False: [], True: []}
    peaks: dict[bool, list[float]] = {False: [], True: []}
    sorted_ok = 0
    for seed in range(args.seed, args.seed + args.episodes):
        trace, peak, heavy, stages = lift_mismatch(env, seed, before_s=BEFORE_S, after_s=AFTER_S)
        sorted_ok += stages["sorted"]
        if np.isnan(peak):
            print(f"seed {seed}: the operator never lifted the box; skipped")
            continue
        traces[heavy].append(trace)
        peaks[heavy].append(peak)
    env.close()

    light, heavy = np.array(peaks[False]) * 1e3, np.array(peaks[True]) * 1e3
    print(f"{args.episodes} episodes, sorted correctly {sorted_ok}/{args.episodes}")
    print("peak vertical mismatch C - E during the lift (mm)")
    print(f"{'':6s} {'n':>3s} {'mean':>7s} {'std':>6s} {'min':>7s} {'max':>7s}")
    for name, v in (("light", light), ("heavy", heavy)):
        if len(v):
            stats = f"{v.mean():7.2f} {v.std():6.2f} {v.min():7.2f} {v.max():7.2f}"
            print(f"{name:6s} {len(v):3d} {stats}")
    if len(light) and len(heavy):
        gap = heavy.min() - light.max()
        print(f"separation: heavy min - light max = {gap:+.2f} mm, AUC = {auc(heavy, light):.3f}")
        print(f"mean difference {heavy.mean() - light.mean():.2f} mm")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, axh) = plt.subplots(
        1, 2, figsize=(11, 3.8), gridspec_kw={"width_ratios": [2, 1]}, constrained_layout=True
    )
    t = (np.arange(round(BEFORE_S / dt) + round(AFTER_S / dt)) - round(BEFORE_S / dt)) * dt
    for is_heavy, colour, label in ((False, "tab:blue", "light"), (True, "tab:red", "heavy")):
        for i, trace in enumerate(traces[is_heavy]):
            ax.plot(t, trace * 1e3, color=colour, alpha=0.35, lw=1, label=label if i == 0 else None)
    op = ConveyorOperator()
    lift_s = op.lift_time + op.hold_time
    ax.axvspan(0.0, lift_s, color="0.9", zorder=0, label="lift phase")
    ax.set_xlabel("time from lift start (s)")
    ax.set_ylabel("mismatch $\\epsilon_z$ = C - E (mm)")
    ax.set_title("Mismatch in conveyor sorting")
    ax.legend(loc="upper right")
    bins = np.linspace(min(light.min(), heavy.min()), max(light.max(), heavy.max()), 30)
    axh.hist(light, bins=bins, color="tab:blue", alpha=0.7, label=f"light (n={len(light)})")
    axh.hist(heavy, bins=bins, color="tab:red", alpha=0.7, label=f"heavy (n={len(heavy)})")
    axh.set_xlabel("peak $\\epsilon_z$ during lift (mm)")
    axh.set_ylabel("episodes")
    axh.legend()
    fig.savefig(args.out, dpi=120)
    print(f"plot saved to {args.out}")


if __name__ == "__main__":
    main()
