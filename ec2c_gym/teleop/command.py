"""``ec2c-gym teleop``: drive an env live from a device, in MuJoCo's viewer, recording or not.

``--device`` is ``keyboard``, ``gamepad``, ``spacemouse`` or ``script:PATH``
(:mod:`ec2c_gym.teleop.devices`); with ``--out`` the saved episodes go into a LeRobot dataset
(:func:`ec2c_gym.datasets.record_live.record_teleop`, ``--resume`` continues one), without it
each episode's outcome is printed. A bad argument or a device that cannot open exits 2 with one
line.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ec2c_gym.envs.registry import REGISTRY
from ec2c_gym.teleop.devices import DEVICES


def add_parser(sub: Any, positive_int: Any) -> None:
    """The ``teleop`` subcommand's arguments."""
    tp = sub.add_parser("teleop", help="drive an env live from a device in MuJoCo's viewer")
    tp.add_argument("--env", required=True, help=f"task id, one of {', '.join(REGISTRY)}")
    tp.add_argument("--device", required=True, help=f"one of {', '.join(DEVICES)}")
    tp.add_argument("--out", type=Path, default=None, help="record the saved episodes here")
    tp.add_argument("--episodes", type=positive_int, default=10, help="episodes to save")
    tp.add_argument("--speed", type=float, default=0.15, help="m/s at a full deflection")
    tp.add_argument("--turn", type=float, default=1.0, help="rad/s at a full deflection")
    tp.add_argument("--seed", type=int, default=0, help="the first episode's seed")
    tp.add_argument("--no-viewer", action="store_true", help="headless, as fast as it runs")
    tp.add_argument("--resume", action="store_true", help="continue the recording in --out")
    tp.add_argument(
        "--wait", action="store_true", help="hold each episode until start (space) or an input"
    )


def run(parser: Any, args: argparse.Namespace) -> int:
    """Run the session (see the module docstring)."""
    import gymnasium as gym

    from ec2c_gym.datasets.parts import RecordError
    from ec2c_gym.teleop.devices import make_device
    from ec2c_gym.teleop.live import LiveOperator, teleop_episodes

    if args.env not in REGISTRY:
        parser.error(f"teleop: unknown env {args.env!r}; known: {', '.join(REGISTRY)}")
    try:
        device = make_device(args.device)
        operator = LiveOperator(device, speed=args.speed, turn=args.turn, wait_for_start=args.wait)
    except ValueError as exc:
        parser.error(f"teleop: {exc}")
    viewer = not args.no_viewer
    if args.out is not None:
        from ec2c_gym.datasets.record_live import record_teleop

        try:
            summary = record_teleop(
                args.env, device, args.out, args.episodes, viewer=viewer, speed=args.speed,
                turn=args.turn, seed=args.seed, resume=args.resume, wait_for_start=args.wait,
            )  # fmt: skip
        except RecordError as exc:
            parser.error(f"teleop: {exc}")
        print(f"{summary.out}: {summary.episodes} episodes ({summary.new_episodes} new)")
        return 0
    env = gym.make(args.env, obs_mode="EC", obs_history=1)
    session = teleop_episodes(env, operator, args.seed, viewer=viewer)
    for n, (seed, episode) in enumerate(session, start=1):
        meta = episode["meta"]
        print(f"seed {seed}: {'success' if meta['success'] else 'failure'}, {meta['steps']} ticks")
        if n >= args.episodes:
            break
    session.close()
    device.close()
    return 0


__all__ = ["add_parser", "run"]
