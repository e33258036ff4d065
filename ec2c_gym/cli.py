"""``ec2c-gym`` command line: ``ec2c-gym demo``."""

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


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="ec2c-gym", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    demo = sub.add_parser("demo", help="roll out every env with its scripted operator")
    demo.add_argument("--episodes", type=_positive_int, default=5, help="episodes per env")
    demo.add_argument("--out", type=Path, default=Path("demo_out"), help="output folder")
    demo.add_argument("--no-video", action="store_true", help="skip the GIFs (no rendering)")
    args = parser.parse_args(argv)
    if args.command == "demo":
        from ec2c_gym.demo import run_demo

        run_demo(args.out, episodes=args.episodes, video=not args.no_video)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
