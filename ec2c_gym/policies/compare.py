"""Drivers side by side on a task's held-out evaluation seeds: the loop that the policy
diagnostics ``tools/plug_alignment.py`` and ``tools/toss_landing.py`` share.

The drivers are ``--policy`` training runs (checked to be runs of that task, none twice) and,
with ``--operators``, the scripted operator. :func:`parser` gives the shared arguments,
:func:`checked` validates them (exit code 2 with one line), :func:`checkpoint` makes a run's
chunk runner as ``evaluate`` does, and :func:`compare` runs every driver's episodes, prints one
line each and writes every episode to ``--json``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ec2c_gym.chunking.report import EVAL_SEED_START
from ec2c_gym.cluster import one_thread
from ec2c_gym.policies.checkpoint import CheckpointPolicy
from ec2c_gym.policies.evaluate import checkpoint_runner
from ec2c_gym.policies.spec import run_spec

#: A driver and its env.
Driver = tuple[Any, Any]


def parser(doc: str) -> argparse.ArgumentParser:
    """The shared arguments: ``--episodes``, ``--policy`` (repeatable), ``--operators``,
    ``--json``."""
    out = argparse.ArgumentParser(description=doc.splitlines()[0])
    out.add_argument("--episodes", type=int, default=20)
    out.add_argument("--policy", action="append", default=[], help="a training run folder")
    out.add_argument("--operators", action="store_true")
    out.add_argument("--json", type=Path)
    return out


def checked(parser: argparse.ArgumentParser, args: argparse.Namespace, env_id: str) -> None:
    """Exit with a usage error unless there is a driver, an episode, and every ``--policy``
    is one run of ``env_id``."""
    if args.episodes < 1 or not (args.policy or args.operators):
        parser.error("give --episodes >= 1 and at least one --policy or --operators")
    for run in args.policy:
        try:
            run_spec(run, env_id)
        except ValueError as exc:
            parser.error(str(exc))
    if len(set(args.policy)) < len(args.policy):
        parser.error("a --policy is given twice")


def checkpoint(run: str, mode: str, latency: float = 0.1) -> Driver:
    """A training run's chunk runner and env, as ``evaluate`` makes them."""
    env, runner = checkpoint_runner(CheckpointPolicy(Path(run) / "pretrained_model"), mode, latency)
    return runner, env


def compare(
    drivers: dict[str, Driver],
    episode: Callable[[Any, Any, int], dict[str, Any]],
    summary: Callable[[list[dict[str, Any]]], str],
    args: argparse.Namespace,
) -> None:
    """``episode(driver, env, seed)`` for every driver on the evaluation seeds, one
    ``summary`` line each; every episode to ``args.json``."""
    one_thread()
    seeds = range(EVAL_SEED_START, EVAL_SEED_START + args.episodes)
    everything = {}
    for name, (drive, env) in drivers.items():
        rows = [episode(drive, env, s) for s in seeds]
        env.close()
        everything[name] = rows
        print(f"{name}: {summary(rows)}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(everything, indent=1))
