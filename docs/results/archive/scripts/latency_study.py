"""Latency study (the paper's Table 6): success and motion jerk of chunked execution under latency.

For each env (default EC2C-ConveyorSort-v7 and EC2C-Toss-v7), each execution mode (``sync``,
``naive_async``, ``temporal_ensemble``, ``inpaint``) and each fixed inference latency (default
100, 200, 300, 400 ms), runs ``--episodes`` seeded episodes (seeds ``--seed`` ..., the same in
every cell) of :class:`ec2c_gym.chunking.planner.OperatorChunkPolicy` through
:class:`ec2c_gym.chunking.runner.ChunkRunner` with the paper's chunking (H = 30 model steps, 15
executed, 3 control ticks per model step at 60 Hz). The chunk policy plans every chunk by
simulating the env's scripted operator forward on a copy of the simulation state at the
inference start (in ``inpaint`` mode from the end of the committed prefix); see that module.

Printed per env, in the layout of the paper's Table 6 (rows = modes, columns = latencies, each
with Succ and Jerk): successes out of episodes and the mean over episodes of each episode's
mean jerk of the executed TCP trajectory (m/s^3, :func:`ec2c_gym.chunking.runner.motion_jerk`: third
forward difference at 60 Hz). For ConveyorSort the paper's numbers (50 real episodes, pi0) are
printed beside in brackets; the simulated jerk is not expected to match the real arm's scale.
A reference line gives the scripted operator itself (one command per tick, no latency), and a
diagnostic table the largest tick-to-tick step of the commanded TCP position (mm, mean over
episodes: a chunk-switch jump shows up there) and the mean episode length (ticks).

Outputs ``latency_study.png`` (success and jerk against latency per mode, one column per env)
and ``latency_study.json`` (every episode) in ``--out``.

Cost: every plan simulates ~90 ticks (20-35 ms on one core). Temporal ensembling infers at
every model step (15x as often as the other modes: ~90 plans per episode against ~7), so its
episodes take ~2.3 s against 0.2-0.4 s. The default study (2 envs x 4 modes x 4 latencies x 20
episodes) took about 8 minutes on one core, three quarters of it temporal ensembling;
``--modes sync,naive_async,inpaint`` takes about 2 minutes, ``--jobs 2`` runs cells in two
processes.

Usage::

    python docs/results/archive/scripts/latency_study.py                # 20 episodes a cell
    python docs/results/archive/scripts/latency_study.py --episodes 50  # the paper's size
    python docs/results/archive/scripts/latency_study.py --env ConveyorSort \\
        --modes naive_async,inpaint --latencies 0,0.2
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import NoReturn

import numpy as np

import ec2c_gym
from ec2c_gym import REGISTRY, _core
from ec2c_gym.chunking.planner import (
    PAPER_HORIZON,
    PAPER_INTERP,
    CellResult,
    run_cell,
    run_operator,
)
from ec2c_gym.chunking.runner import MODES
from ec2c_gym.robot.config import CONTROL_DT_S

DEFAULT_ENVS = ("EC2C-ConveyorSort-v7", "EC2C-Toss-v7")
DEFAULT_LATENCIES = (0.1, 0.2, 0.3, 0.4)
LABELS = {
    "sync": "Sync",
    "naive_async": "Naive Async",
    "temporal_ensemble": "Temporal Ensemble",
    "inpaint": "Ours (Inpaint)",
}
#: The paper's Table 6 (ConveyorSort, pi0, 50 episodes): latency (s) -> (successes, jerk m/s^3).
PAPER_TABLE6: dict[str, dict[float, tuple[int, float]]] = {
    "naive_async": {0.1: (50, 0.75), 0.2: (47, 0.80), 0.3: (45, 1.01), 0.4: (40, 1.28)},
    "inpaint": {0.1: (50, 0.75), 0.2: (48, 0.78), 0.3: (48, 0.82), 0.4: (45, 0.88)},
}
PAPER_ENV = "EC2C-ConveyorSort-v7"
PAPER_EPISODES = 50


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def _env_id(name: str) -> str:
    """A registered id from its full or short name (``Toss``, ``conveyorsort``...)."""
    known = list(ec2c_gym.REGISTRY)
    for env_id in known:
        short = env_id.removeprefix("EC2C-").rsplit("-v", 1)[0]
        if name.lower() in (env_id.lower(), short.lower()):
            return env_id
    raise ValueError(f"unknown env {name!r}; known: {', '.join(known)}")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = _Parser(
        prog="latency_study.py",
        description=(__doc__ or "").splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--env",
        action="append",
        default=None,
        help="env id or short name, repeatable or comma-separated "
        f"(default: {', '.join(DEFAULT_ENVS)})",
    )
    p.add_argument("--episodes", type=int, default=20, help="episodes per cell (default 20)")
    p.add_argument("--seed", type=int, default=0, help="first episode seed (default 0)")
    p.add_argument(
        "--latencies",
        default=",".join(f"{x:g}" for x in DEFAULT_LATENCIES),
        help="comma-separated inference latencies in seconds (default 0.1,0.2,0.3,0.4)",
    )
    p.add_argument(
        "--modes", default=",".join(MODES), help=f"comma-separated subset of {', '.join(MODES)}"
    )
    p.add_argument("--jobs", type=int, default=1, help="parallel worker processes (default 1)")
    p.add_argument("--out", type=Path, default=Path("latency_study_out"), help="output folder")
    p.add_argument("--no-plot", action="store_true", help="do not write the plot")
    args = p.parse_args(argv)

    if args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    if args.jobs < 1:
        p.error(f"--jobs must be >= 1, got {args.jobs}")
    try:
        names = [n.strip() for e in (args.env or DEFAULT_ENVS) for n in e.split(",")]
        envs = list(dict.fromkeys(_env_id(n) for n in names if n))
    except ValueError as exc:
        p.error(str(exc))
    if not envs:
        p.error("--env names no env")
    for env_id in envs:
        if env_id not in REGISTRY:
            p.error(f"{env_id} has no scripted operator")
    modes = list(dict.fromkeys(m.strip() for m in args.modes.split(",") if m.strip()))
    bad = [m for m in modes if m not in MODES]
    modes = sorted(set(modes) - set(bad), key=MODES.index)
    if bad or not modes:
        p.error(
            f"--modes must be a comma-separated subset of {', '.join(MODES)}, got {args.modes!r}"
        )
    try:
        latencies = [float(x) for x in args.latencies.split(",") if x.strip()]
    except ValueError:
        p.error(f"--latencies must be comma-separated seconds, got {args.latencies!r}")
    if not latencies:
        p.error("--latencies names no latency")
    for lat in latencies:
        if not math.isfinite(lat) or lat < 0:
            p.error(f"--latencies must be finite and >= 0 s, got {lat}")
        ticks = _core.latency_to_ticks(lat, CONTROL_DT_S)
        for mode in modes:
            limit = _core.ChunkExecutor(
                7, horizon=PAPER_HORIZON, interp=PAPER_INTERP, mode=mode
            ).max_latency_ticks
            if limit is not None and ticks > limit:
                p.error(
                    f"latency {lat:g} s ({ticks} ticks) exceeds the {mode} limit of {limit} "
                    f"ticks ({limit * CONTROL_DT_S:.3f} s)"
                )
    args.envs, args.mode_list, args.latency_list = envs, modes, list(dict.fromkeys(latencies))
    return args


# ---------------------------------------------------------------------------------- table
def _ms(lat: float) -> str:
    return f"{lat * 1000:g} ms"


def format_table(
    env_id: str,
    cells: dict[tuple[str, float], CellResult],
    modes: list[str],
    latencies: list[float],
    operator: CellResult | None,
) -> str:
    """The Table 6 layout for one env: rows = modes, per latency ``Succ Jerk [paper]``."""
    paper = env_id == PAPER_ENV
    colw = 26 if paper else 14
    n = next(iter(cells.values())).episodes
    lines = [
        f"{env_id}: success and mean jerk (m/s^3) under inference latency, {n} episodes per "
        "cell" + (f" [paper Table 6, {PAPER_EPISODES} real episodes]" if paper else "")
    ]
    head = f"{'':18s}|" + "|".join(f"{_ms(lat):^{colw}s}" for lat in latencies)
    sub = f"{'Mode':18s}|" + "|".join(
        f"{'Succ':>6s} {'Jerk':>6s}" + (f" {'[paper]':^12s}" if paper else "").ljust(colw - 13)
        for _ in latencies
    )
    lines += [head, sub, "-" * len(head)]
    for mode in modes:
        row = f"{LABELS[mode]:18s}|"
        parts = []
        for lat in latencies:
            c = cells[(mode, lat)]
            s = f"{c.successes:>3d}/{c.episodes:<2d} {c.mean_jerk:6.2f}"
            ref = PAPER_TABLE6.get(mode, {}).get(lat) if paper else None
            if paper:
                s += f" [{ref[0]}/{PAPER_EPISODES} {ref[1]:.2f}]" if ref else ""
            parts.append(s.ljust(colw))
        lines.append(row + "|".join(parts))
    if operator is not None:
        lines.append(
            f"Scripted operator (one command per tick, no chunking, no latency): "
            f"{operator.successes}/{operator.episodes}, jerk {operator.mean_jerk:.2f} m/s^3, "
            f"largest command step {np.mean(operator.max_command_steps) * 1e3:.1f} mm"
        )
    return "\n".join(lines)


def format_diagnostics(
    cells: dict[tuple[str, float], CellResult], modes: list[str], latencies: list[float]
) -> str:
    """Largest command step (mm, mean over episodes) / mean episode length (ticks)."""
    colw = 16
    lines = [
        "  largest tick-to-tick command step (mm, mean over episodes) / mean episode ticks",
        f"  {'':18s}|" + "|".join(f"{_ms(lat):^{colw}s}" for lat in latencies),
    ]
    for mode in modes:
        parts = []
        for lat in latencies:
            c = cells[(mode, lat)]
            step = np.mean(c.max_command_steps) * 1e3
            ticks = np.mean([r.steps for r in c.reports])
            parts.append(f"{step:6.1f} / {ticks:5.0f}".center(colw))
        lines.append(f"  {LABELS[mode]:18s}|" + "|".join(parts))
    return "\n".join(lines)


def format_cost(cells: dict[tuple[str, float], CellResult], modes: list[str]) -> str:
    parts = []
    for mode in modes:
        cs = [c for (m, _), c in cells.items() if m == mode]
        secs = sum(c.seconds for c in cs)
        eps = sum(c.episodes for c in cs)
        plans = sum(c.n_plans for c in cs)
        plan_s = sum(c.plan_seconds for c in cs)
        parts.append(
            f"{LABELS[mode]} {secs / eps:.2f} s/episode ({plans / eps:.0f} plans, "
            f"{1e3 * plan_s / max(plans, 1):.0f} ms each)"
        )
    return "  cost: " + "; ".join(parts)


# ---------------------------------------------------------------------------------- plot
def plot(path: Path, results, envs, modes, latencies, operators) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(envs), figsize=(5.5 * len(envs), 7), squeeze=False)
    x = np.array(latencies) * 1000
    for col, env_id in enumerate(envs):
        ax_s, ax_j = axes[0, col], axes[1, col]
        for mode in modes:
            cs = [results[env_id][(mode, lat)] for lat in latencies]
            (line,) = ax_s.plot(
                x, [100 * c.successes / c.episodes for c in cs], "o-", label=LABELS[mode]
            )
            ax_j.plot(x, [c.mean_jerk for c in cs], "o-", color=line.get_color())
            ref = PAPER_TABLE6.get(mode, {}) if env_id == PAPER_ENV else {}
            if ref:
                lx = [lat * 1000 for lat in sorted(ref)]
                ax_s.plot(
                    lx,
                    [100 * ref[lat][0] / PAPER_EPISODES for lat in sorted(ref)],
                    "x:",
                    color=line.get_color(),
                    label=f"{LABELS[mode]} (paper)",
                )
        op = operators.get(env_id)
        if op is not None:
            ax_s.axhline(100 * op.successes / op.episodes, color="k", ls="--", lw=1)
            ax_j.axhline(op.mean_jerk, color="k", ls="--", lw=1, label="operator (no chunking)")
        ax_s.set_title(env_id)
        ax_s.set_ylabel("success (%)")
        ax_s.set_ylim(-5, 105)
        ax_j.set_ylabel("mean jerk (m/s$^3$)")
        ax_j.set_xlabel("inference latency (ms)")
        ax_s.legend(fontsize=7)
        ax_j.legend(fontsize=7)
        for ax in (ax_s, ax_j):
            ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------------------------- main
def _cell_json(c: CellResult) -> dict:
    return {
        "env_id": c.env_id,
        "mode": c.mode,
        "latency_s": c.latency_s,
        "successes": c.successes,
        "episodes": c.episodes,
        "mean_jerk": c.mean_jerk,
        "seconds": c.seconds,
        "n_plans": c.n_plans,
        "plan_seconds": c.plan_seconds,
        "episodes_detail": [
            {
                "seed": r.seed,
                "success": r.success,
                "stages": r.stages,
                "steps": r.steps,
                "jerk": r.jerk,
                "jerk_max": r.jerk_max,
                "n_inferences": r.n_inferences,
                "mean_latency_ticks": r.mean_latency_ticks,
                "max_command_step_m": s,
                "unstable": r.unstable,
            }
            for r, s in zip(c.reports, c.max_command_steps, strict=True)
        ],
    }


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    seeds = list(range(args.seed, args.seed + args.episodes))
    envs, modes, latencies = args.envs, args.mode_list, args.latency_list
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    # Temporal ensembling first: it is the slowest, which balances parallel workers.
    tasks = [
        (env_id, mode, lat)
        for env_id in envs
        for mode in sorted(modes, key=lambda m: (m != "temporal_ensemble", MODES.index(m)))
        for lat in latencies
    ]
    print(
        f"latency study: {len(envs)} env(s) x {len(modes)} mode(s) x {len(latencies)} "
        f"latenc{'y' if len(latencies) == 1 else 'ies'} = {len(tasks)} cells, "
        f"{args.episodes} episodes each (seeds {seeds[0]}-{seeds[-1]}), {args.jobs} job(s)",
        flush=True,
    )
    operators: dict[str, CellResult] = {}
    for env_id in envs:
        operators[env_id] = op = run_operator(env_id, seeds)
        print(
            f"  {env_id} scripted operator: {op.successes}/{op.episodes}, jerk "
            f"{op.mean_jerk:.2f} m/s^3 ({op.seconds:.1f} s)",
            flush=True,
        )
    results: dict[str, dict[tuple[str, float], CellResult]] = {e: {} for e in envs}

    def report(i: int, cell: CellResult) -> None:
        results[cell.env_id][(cell.mode, cell.latency_s)] = cell
        elapsed = time.perf_counter() - t_start
        print(
            f"  [{i:>2d}/{len(tasks)}] {cell.env_id} {cell.mode:<17s} {_ms(cell.latency_s):>7s}: "
            f"{cell.successes}/{cell.episodes}, jerk {cell.mean_jerk:.2f} m/s^3 "
            f"({cell.seconds:.1f} s; {elapsed:.0f} s elapsed)",
            flush=True,
        )

    if args.jobs == 1:
        for i, (env_id, mode, lat) in enumerate(tasks, 1):
            report(i, run_cell(env_id, mode, lat, seeds))
    else:
        with ProcessPoolExecutor(args.jobs, mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(run_cell, e, m, lat, seeds) for e, m, lat in tasks]
            for i, fut in enumerate(as_completed(futures), 1):
                report(i, fut.result())

    total = time.perf_counter() - t_start
    print()
    for env_id in envs:
        print(format_table(env_id, results[env_id], modes, latencies, operators[env_id]))
        print(format_diagnostics(results[env_id], modes, latencies))
        print(format_cost(results[env_id], modes))
        print()
    print(f"study time {total:.0f} s ({args.jobs} job(s))")
    with open(args.out / "latency_study.json", "w") as f:
        json.dump(
            {
                "episodes": args.episodes,
                "seeds": seeds,
                "latencies_s": latencies,
                "modes": modes,
                "horizon": PAPER_HORIZON,
                "interp": PAPER_INTERP,
                "seconds": total,
                "operator": [_cell_json(operators[e]) for e in envs],
                "cells": [_cell_json(c) for e in envs for c in results[e].values()],
            },
            f,
            indent=1,
        )
    if not args.no_plot:
        plot(args.out / "latency_study.png", results, envs, modes, latencies, operators)
        print(f"wrote {args.out / 'latency_study.png'} and {args.out / 'latency_study.json'}")
    else:
        print(f"wrote {args.out / 'latency_study.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
