"""The console script: the demo runs and writes its outputs; bad arguments exit 2, one line."""

from __future__ import annotations

import subprocess
import sys

import pytest


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ec2c_gym.cli", *args], capture_output=True, text=True, timeout=600
    )


#: Refusals that import the rl extra's stable-baselines3 (and torch) first: seconds each.
RL_REFUSALS = [
    ("rl", "--env", "EC2C-Wipe-v7", "--algo", "ppo", "--demos", "2", "--out", "x"),
    ("rl", "--env", "EC2C-Nope-v7", "--algo", "ppo", "--out", "x"),
    ("rl", "--env", "EC2C-Wipe-v7", "--algo", "ppo", "--reward-weights", "fly=1", "--out", "x"),
]


@pytest.mark.parametrize(
    "args",
    [
        ("demo", "--episodes", "0"),
        ("demo", "--episodes", "many"),
        ("demo", "--bogus"),
        ("nonsense",),
        (),
        ("rl", "--env", "EC2C-Wipe-v7", "--algo", "dqn", "--out", "x"),
        ("rl", "--env", "EC2C-Wipe-v7", "--algo", "ppo", "--reward-weights", "press", "--out", "x"),
        *(pytest.param(args, marks=pytest.mark.slow) for args in RL_REFUSALS),
        ("reproduce", "table9"),
        ("reproduce", "main_results", "--seeds", "0"),
        ("reproduce", "main_results", "--policy", "pi0"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args):
    proc = _run(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0]


@pytest.mark.slow
def test_demo_reports_every_env_and_writes_plot_and_video(tmp_path):
    proc = _run("demo", "--episodes", "1", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    for stem in ("plugclear-v8", "plugblind-v8"):
        assert (tmp_path / f"{stem}.png").stat().st_size > 1000
        assert (tmp_path / f"{stem}.gif").stat().st_size > 1000
    assert "EC2C-PlugClear-v8" in proc.stdout and "success 1/1" in proc.stdout
    # One column of plots per arm: the bimanual Microwave's figure is twice as wide.
    import imageio.v3 as iio

    single, double = (iio.imread(tmp_path / f"{s}-v7.png").shape[1] for s in ("toss", "microwave"))
    assert double == 2 * single


def test_demo_names_a_camera_some_task_lacks_in_one_line(tmp_path):
    proc = _run("demo", "--episodes", "1", "--out", str(tmp_path), "--camera", "nope")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no camera named 'nope'" in lines[0]
