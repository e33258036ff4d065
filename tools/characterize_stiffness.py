"""Effective Cartesian stiffness under quasi-static rigid contact, beside the paper's Table 2.

Prints k (N/m) and R^2 per axis in the contracted and extended pose in the paper's layout,
with the paper's values beside them, and saves a force-vs-mismatch plot.
Usage: ``python tools/characterize_stiffness.py [--out stiffness.png] [--gain-scale 1.0]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ec2c_gym.studies.stiffness import AXES, PAPER_TABLE2, POSES, measure_stiffness


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("stiffness.png"))
    parser.add_argument("--gain-scale", type=float, default=1.0)
    parser.add_argument("--gravcomp-scale", type=float, default=0.9)
    parser.add_argument(
        "--contact-variation",
        type=float,
        default=0.0,
        help="0 (default): the nominal servo of Table 2; above 0 one drawn arm (seed 0)",
    )
    args = parser.parse_args()
    results = {
        (axis, pose): measure_stiffness(
            pose,
            axis,
            gain_scale=args.gain_scale,
            gravcomp_scale=args.gravcomp_scale,
            contact_variation=args.contact_variation,
        )
        for axis in AXES
        for pose in POSES
    }
    print("Effective stiffness k (N/m) and R^2 - simulation [paper]")
    print(
        f"{'Axis':6s} | {'Contracted k':>18s} {'R^2':>14s} | {'Extended k':>18s} "
        f"{'R^2':>14s} | {'Change':>14s}"
    )
    for axis in AXES:
        rc, re = results[(axis, "contracted")], results[(axis, "extended")]
        pc, pe = PAPER_TABLE2[(axis, "contracted")], PAPER_TABLE2[(axis, "extended")]
        change = 100 * (re.k_n_per_m / rc.k_n_per_m - 1)
        pchange = 100 * (pe[0] / pc[0] - 1)
        print(
            f"{axis:6s} | {rc.k_n_per_m:8.0f} [{pc[0]:6.0f}] {rc.r2:6.3f} [{pc[1]:.3f}] | "
            f"{re.k_n_per_m:8.0f} [{pe[0]:6.0f}] {re.r2:6.3f} [{pe[1]:.3f}] | "
            f"{change:+5.0f}% [{pchange:+4.0f}%]"
        )
    print("Deviation from the paper (k_sim / k_paper - 1):")
    for (axis, pose), r in results.items():
        print(
            f"  {axis} {pose:10s} {100 * (r.k_n_per_m / PAPER_TABLE2[(axis, pose)][0] - 1):+6.1f}%"
        )

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    for ax, axis in zip(axes, AXES, strict=True):
        for pose, colour in (("contracted", "tab:blue"), ("extended", "tab:red")):
            r = results[(axis, pose)]
            x = r.mismatch_m * 1000
            ax.plot(x, r.force_n, "o", color=colour, label=f"{pose}: k={r.k_n_per_m:.0f} N/m")
            xs = np.linspace(0, x.max(), 10)
            ax.plot(xs, r.k_n_per_m * xs / 1000 + r.intercept_n, "-", color=colour, alpha=0.6)
        ax.set_title(f"{axis} axis")
        ax.set_xlabel("mismatch C - E (mm)")
        ax.set_ylabel("contact force (N)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"plot saved to {args.out.resolve()}")


if __name__ == "__main__":
    main()
