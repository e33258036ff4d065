"""Heavy vs light: the vertical command-execution mismatch while lifting (the paper's Fig. 8).

Runs N seeded EC2C-ConveyorSort-v7 episodes with the scripted operator (the env draws each
box's mass), records ``info["mismatch"][2]`` (C - E in z) around the lift, prints the
distribution of its peak during the lift phase (lift and hold) for light and heavy boxes with two
separation measures (the gap between the lightest heavy peak and the heaviest light peak, and
the AUC: the fraction of heavy/light pairs where the heavy peak is the larger), and saves a plot:
the traces aligned at lift start (heavy red, light blue) beside a histogram of the peaks.

Usage: ``python tools/mass_mismatch.py [--episodes 40] [--out mass_mismatch.png]``; any
further ``--speed``, ``--payload-mass``, ``--command-delay`` change the env's defaults.

``--classifier N`` also measures whether E alone reveals the mass, for each encoder model (exact,
the default, 4x coarser) and with the human model's lift and wrist variation off and on: over N
episodes of the operator with the human model, the 9-step, 20 Hz window (T_obs 9, the policy's)
30 frames after the top of the lift, E-only ``(9, 7)`` or [E, C] ``(9, 14)``, standardised, is
classified heavy vs light by a ridge classifier (lambda 1) under 5-fold cross-validation by
episode; it prints the held-out accuracy of each input. A policy that predicts C from E alone can
only use the mass if E carries it; the gap between the two accuracies is what the mismatch adds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym.operators.conveyor import ConveyorOperator, lift_mismatch

BEFORE_S, AFTER_S = 0.5, 1.5


def auc(heavy: np.ndarray, light: np.ndarray) -> float:
    """P(heavy peak > light peak) over all pairs (ties count half)."""
    diff = heavy[:, None] - light[None, :]
    return float(((diff > 0).sum() + 0.5 * (diff == 0).sum()) / diff.size)


def lift_windows(
    env_id: str, seeds: range, human: bool = True, variation: bool = True, **env_kwargs
):
    """Per episode: the E and C windows (9, 7) 30 frames after the top of the lift, and the
    label (heavy); episodes whose operator never lifted are left out."""
    from ec2c_gym.envs.episode import run_episode
    from ec2c_gym.operators.human import NO_VARIATION, HumanModelConfig, HumanOperator

    config = HumanModelConfig() if variation else HumanModelConfig(**NO_VARIATION)

    env = gym.make(env_id, obs_mode="EC", obs_history=9, history_stride=3, **env_kwargs)
    e_rows, c_rows, labels = [], [], []
    for seed in seeds:
        inner = ConveyorOperator()
        op = HumanOperator(inner, config) if human else inner
        windows: list[tuple[np.ndarray, np.ndarray]] = []
        run_episode(
            env, op, seed, on_step=lambda o, *_, w=windows: w.append((o["execution"], o["command"]))
        )
        if inner.lift_tick is None:
            continue
        t = inner.lift_tick + inner.lift_ticks + 30
        if t < len(windows):
            e_rows.append(windows[t][0].ravel())
            c_rows.append(windows[t][1].ravel())
            labels.append(bool(env.unwrapped.record.heavy))
    env.close()
    return np.array(e_rows), np.array(c_rows), np.array(labels)


def ridge_cv_accuracy(x: np.ndarray, y: np.ndarray, folds: int = 5, lam: float = 1.0) -> float:
    """Held-out accuracy of a ridge classifier (targets +-1) under k-fold cross-validation."""
    order = np.random.default_rng(0).permutation(len(y))
    hits = 0
    for k in range(folds):
        test = order[k::folds]
        train = np.setdiff1d(order, test)
        mu, sd = x[train].mean(0), x[train].std(0) + 1e-12
        a = (x[train] - mu) / sd
        w = np.linalg.solve(a.T @ a + lam * np.eye(a.shape[1]), a.T @ np.where(y[train], 1, -1))
        hits += int(((((x[test] - mu) / sd) @ w > 0) == y[test]).sum())
    return hits / len(y)


def classifier_table(seeds: range) -> None:
    """Held-out accuracy of E-only and [E, C] windows per encoder model and operator variation."""
    from ec2c_gym.robot.constants import ENCODER_RESOLUTION_RAD as RES

    encoders = {
        "exact": {"encoder_resolution": 0.0, "encoder_noise": 0.0},
        "default (0.38 mrad)": {},
        "4x (1.5 mrad)": {"encoder_resolution": 4 * RES, "encoder_noise": 4 * RES},
    }
    print("| encoders | operator variation | episodes (heavy) | E only | [E, C] |")
    print("|---|---|---|---|---|")
    for name, kwargs in encoders.items():
        for variation in (False, True):
            e, c, y = lift_windows("EC2C-ConveyorSort-v7", seeds, variation=variation, **kwargs)
            print(
                f"| {name} | {'on' if variation else 'off'} | {len(y)} ({int(y.sum())}) | "
                f"{ridge_cv_accuracy(e, y):.3f} | {ridge_cv_accuracy(np.hstack([e, c]), y):.3f} |",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--out", type=Path, default=Path("mass_mismatch.png"))
    parser.add_argument("--speed", type=float, default=0.08, help="conveyor speed (m/s)")
    parser.add_argument("--payload-mass", type=float, default=0.0)
    parser.add_argument("--command-delay", type=float, default=0.03)
    parser.add_argument("--classifier", type=int, default=0, help="episodes for the classifier")
    args = parser.parse_args()
    if args.classifier:
        classifier_table(range(args.seed, args.seed + args.classifier))
        if args.episodes == 0:
            return

    env = gym.make(
        "EC2C-ConveyorSort-v7",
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

    if not (len(light) and len(heavy)):
        print("one mass only: no plot")
        return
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
