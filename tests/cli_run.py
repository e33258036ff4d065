"""``ec2c-gym`` as a user runs it: a subprocess of the installed command line, output captured."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

#: The command line, as ``ec2c-gym`` (the console script) runs it.
CLI = [sys.executable, "-m", "ec2c_gym.cli"]


def run_cli(
    *args: str, cwd: Path | str | None = None, timeout: float = 1800
) -> subprocess.CompletedProcess:
    """``ec2c-gym ARGS`` in ``cwd``, its stdout and stderr captured as text."""
    return subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout)
