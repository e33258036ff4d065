"""``ec2c-gym`` command line: ``ec2c-gym demo``, ``ec2c-gym record``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NoReturn


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        # One line and exit code 2, as every bad-input path of the project does.
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _int_at_least(minimum: int, what: str):
    """An argparse type: an integer >= ``minimum``, named ``what`` in the error."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        return value

    return parse


_positive_int = _int_at_least(1, "a positive integer")
_non_negative_int = _int_at_least(0, "an integer >= 0")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="ec2c-gym", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    demo = sub.add_parser("demo", help="roll out every env with its scripted operator")
    demo.add_argument("--episodes", type=_positive_int, default=5, help="episodes per env")
    demo.add_argument("--out", type=Path, default=Path("demo_out"), help="output folder")
    demo.add_argument("--no-video", action="store_true", help="skip the GIFs (no rendering)")
    rec = sub.add_parser(
        "record",
        help="record teleoperation demos into a LeRobot dataset (needs ec2c-gym[lerobot])",
    )
    rec.add_argument("--env", required=True, help="task id, e.g. EC2C-PlugBlind-v1")
    rec.add_argument("--episodes", type=_positive_int, required=True, help="episodes to keep")
    rec.add_argument("--out", type=Path, required=True, help="dataset folder (must not exist)")
    rec.add_argument("--workers", type=_positive_int, default=1, help="simulation processes")
    rec.add_argument("--keep-failures", action="store_true", help="keep failed episodes too")
    rec.add_argument(
        "--cameras", default="", help="comma-separated cameras to record as video (wrist,head)"
    )
    rec.add_argument(
        "--image-size", type=_positive_int, nargs=2, default=(96, 96), metavar=("H", "W")
    )
    rec.add_argument("--seed", type=_non_negative_int, default=0, help="first episode seed")
    rec.add_argument(
        "--no-human-model", action="store_true", help="bare scripted operator (no human model)"
    )
    rec.add_argument("--resume", action="store_true", help="continue an interrupted recording")
    rec.add_argument("--part-size", type=_positive_int, default=25, help="episodes per checkpoint")
    args = parser.parse_args(argv)
    if args.command == "demo":
        from ec2c_gym.demo import run_demo

        run_demo(args.out, episodes=args.episodes, video=not args.no_video)
    elif args.command == "record":
        return _record(parser, args)
    return 0


def _record(parser: _Parser, args: argparse.Namespace) -> int:
    from ec2c_gym.datasets.record import RecordError, record

    cameras = tuple(c.strip() for c in args.cameras.split(",") if c.strip())
    try:
        summary = record(
            args.env,
            args.episodes,
            args.out,
            workers=args.workers,
            keep_failures=args.keep_failures,
            cameras=cameras,
            image_size=tuple(args.image_size),
            seed=args.seed,
            human_model=not args.no_human_model,
            resume=args.resume,
            part_size=args.part_size,
        )
    except RecordError as exc:
        parser.error(f"record: {exc}")
    except KeyboardInterrupt:
        sys.stderr.write(f"ec2c-gym: interrupted; continue with --resume --out {args.out}\n")
        return 130
    if summary.new_episodes == 0:
        print(f"{summary.out}: already holds {summary.episodes} episodes; nothing to do")
    else:
        print(
            f"{summary.out}: {summary.episodes} episodes ({summary.new_episodes} new, "
            f"{summary.successes}/{summary.tried} simulated successful, "
            f"{summary.episodes_per_minute:.1f} episodes/min)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
