"""RL learning curves from scratch: stage rates on held-out episodes over training, per seed.

Each target is one task and the stage whose held-out rate the curve follows; every seed is one
``ec2c-gym rl`` run (PPO, this project's defaults, the env's default dense reward), two runs at
a time on this 2-core machine. ``--report`` reads the runs' ``eval.csv`` files and writes the
markdown table (start and end rate of the stage per seed, their mean and spread, wall time)
and one figure per target.

    python tools/rl_curves.py --target plug_grasp --seeds 0 1 2 --out runs/rl_curves
    python tools/rl_curves.py --report --out runs/rl_curves   # docs/results/rl_curves.md

Episodes are shortened (``max_episode_steps``) where the stage comes early in the task: a
stage-targeted run needs no time for the later stages. Why each target and budget was chosen
is in ``docs/results/rl_curves.md``, written before the runs.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path

#: target -> env, followed stage, the next stage (reported beside it), algorithm, steps per
#: seed, episode length (steps).
TARGETS: dict[str, dict] = {
    "plug_grasp": {
        "env": "EC2C-PlugClear-v8",
        "stage": "grasped",
        "next": "aligned",
        "algo": "ppo",
        "steps": 1_500_000,
        "episode_steps": 300,
    },
    "wipe_press": {
        "env": "EC2C-Wipe-v7",
        "stage": "pressing",
        "next": "effective",
        "algo": "ppo",
        "steps": 300_000,
        "episode_steps": 300,
    },
    "conveyor_grasp": {
        "env": "EC2C-ConveyorSort-v7",
        "stage": "grasped",
        "next": "placed",
        "algo": "ppo",
        "steps": 1_500_000,
        "episode_steps": 360,
    },
}


def command(target: str, seed: int, out: Path, steps: int | None, quick: bool) -> list[str]:
    t = TARGETS[target]
    n_steps = 2_048 if quick else (steps or t["steps"])
    every = max(n_steps // 15, 1_024)
    return [
        sys.executable, "-m", "ec2c_gym.cli", "rl", "--env", t["env"], "--algo", t["algo"],
        "--steps", str(n_steps), "--n-envs", "16", "--seed", str(seed),
        "--eval-every", str(every), "--checkpoint-every", str(every),
        "--eval-episodes", "4" if quick else "20",
        "--max-episode-steps", str(t["episode_steps"]),
        "--out", str(out / target / f"seed{seed}"),
    ]  # fmt: skip


def run(args: argparse.Namespace) -> None:
    pending = [(s, command(args.target, s, args.out, args.steps, args.quick)) for s in args.seeds]
    running: list[tuple[int, subprocess.Popen, float]] = []
    times: dict[int, float] = {}
    while pending or running:
        while pending and len(running) < args.parallel:
            seed, cmd = pending.pop(0)
            extra = ["--resume"] if (args.out / args.target / f"seed{seed}").exists() else []
            running.append((seed, subprocess.Popen(cmd + extra), time.perf_counter()))
        time.sleep(1.0)
        for item in list(running):
            seed, proc, t0 = item
            if proc.poll() is not None:
                if proc.returncode:
                    raise SystemExit(f"seed {seed} failed with exit code {proc.returncode}")
                times[seed] = time.perf_counter() - t0
                running.remove(item)
    folder = args.out / args.target
    folder.mkdir(parents=True, exist_ok=True)
    old = (
        json.loads((folder / "times.json").read_text()) if (folder / "times.json").exists() else {}
    )
    (folder / "times.json").write_text(json.dumps({**old, **{str(k): v for k, v in times.items()}}))


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path) as f:
        return list(csv.DictReader(f))


def report(out: Path, doc: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    header = (
        "| target | env | stage | seed | start | end | best | next stage at the end | wall (s) |"
    )
    lines = [header, "|---|---|---|---|---|---|---|---|---|"]
    for target, t in TARGETS.items():
        folder = out / target
        seeds = sorted(folder.glob("seed*/eval.csv"))
        if not seeds:
            continue
        times = (
            json.loads((folder / "times.json").read_text())
            if (folder / "times.json").exists()
            else {}
        )
        key = f"{t['stage']}_rate"
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ends, starts = [], []
        for path in seeds:
            rows = _rows(path)
            x = [int(r["timesteps"]) for r in rows]
            y = [float(r[key]) for r in rows]
            seed = path.parent.name.removeprefix("seed")
            ax.plot(x, y, marker=".", label=f"seed {seed}")
            starts.append(y[0])
            ends.append(y[-1])
            wall = times.get(seed)
            nxt = f"{t['next']} {float(rows[-1][t['next'] + '_rate']):.2f}"
            lines.append(
                f"| {target} | {t['env']} | {t['stage']} | {seed} | {y[0]:.2f} | {y[-1]:.2f} | "
                f"{max(y):.2f} | {nxt} | {'' if wall is None else f'{wall:.0f}'} |"
            )
        lines.append(
            f"| {target} | | | mean +- sd | {np.mean(starts):.2f} +- {np.std(starts):.2f} | "
            f"{np.mean(ends):.2f} +- {np.std(ends):.2f} | | | |"
        )
        title = f"{t['env']}: {t['stage']} (PPO from scratch)"
        ax.set(xlabel="timesteps", ylabel=f"{t['stage']} rate (held-out)", title=title)
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(doc.parent / f"rl_curve_{target}.png", dpi=100)
        plt.close(fig)
    table = "\n".join(lines) + "\n"
    text = doc.read_text() if doc.exists() else ""
    start, end = "<!-- table -->\n", "<!-- /table -->\n"
    if start in text and end in text:
        text = text[: text.index(start) + len(start)] + table + text[text.index(end) :]
    else:
        text += start + table + end
    doc.write_text(text)
    print(table)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", choices=sorted(TARGETS))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=None, help="override the target's steps")
    parser.add_argument("--parallel", type=int, default=2, help="runs at a time")
    parser.add_argument("--quick", action="store_true", help="2,048 steps per seed (tests)")
    parser.add_argument("--out", type=Path, default=Path("runs/rl_curves"))
    parser.add_argument("--report", action="store_true", help="tabulate and plot the runs")
    parser.add_argument("--doc", type=Path, default=Path("docs/results/rl_curves.md"))
    args = parser.parse_args()
    if args.report:
        report(args.out, args.doc)
    elif args.target is None:
        parser.error("--target is required unless --report")
    else:
        run(args)


if __name__ == "__main__":
    main()
