"""Recording with cameras at the model rate, and the recorder's batched episode save."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
pytest.importorskip("lerobot", reason="needs the lerobot extra")

import ec2c_gym.datasets.parts as parts
from ec2c_gym.datasets.record import RecordError, record
from ec2c_gym.datasets.simulate import make_env_and_operator
from ec2c_gym.envs.episode import run_episode
from ec2c_gym.envs.registry import PLUG_CLEAR

pytestmark = pytest.mark.lerobot

ENV = PLUG_CLEAR


def _frames(fps: int, ticks: int) -> list[np.ndarray]:
    env, operator = make_env_and_operator(
        ENV, cameras=("wrist",), image_size=(32, 32), camera_fps=fps
    )
    frames: list[np.ndarray] = []

    def keep(obs, info, action, next_obs, next_info):
        if not frames:
            frames.append(obs["images"]["wrist"])
        frames.append(next_obs["images"]["wrist"])

    run_episode(env, operator, 0, on_step=keep)
    assert len(frames) > ticks
    return frames[: ticks + 1]


def test_cameras_render_at_the_camera_rate_and_hold_between():
    """At 20 frames a second each frame is held for 3 ticks and the next one is new; at 60
    every tick renders (the arm moves from the first tick, so new frames differ)."""
    held = _frames(20, 30)
    for k in range(0, 30, 3):
        assert np.array_equal(held[k], held[k + 1]) and np.array_equal(held[k], held[k + 2])
    assert sum(not np.array_equal(held[k], held[k + 3]) for k in range(0, 27, 3)) >= 5
    every = _frames(60, 30)
    assert sum(not np.array_equal(every[k], every[k + 1]) for k in range(30)) >= 15


@pytest.mark.parametrize("fps", [7, 0, 120])
def test_a_camera_rate_that_does_not_divide_the_control_rate_is_refused(tmp_path, fps):
    out = tmp_path / "x"
    with pytest.raises(RecordError, match="camera_fps"):
        record(ENV, 1, out, cameras=("wrist",), camera_fps=fps, progress=False)
    assert not out.exists()
    cli = [sys.executable, "-m", "ec2c_gym.cli", "record", "--env", ENV, "--episodes", "1"]
    args = [*cli, "--cameras", "wrist", "--camera-fps", "7", "--out", str(out)]
    result = subprocess.run(args, capture_output=True, text=True)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "camera_fps must divide the control rate 60" in result.stderr


def _tables(root) -> list:
    import pyarrow.parquet as pq

    return [pq.read_table(f).to_pylist() for f in sorted((root / "data").rglob("*.parquet"))]


@pytest.mark.slow
def test_the_batched_save_writes_the_tables_lerobot_writes(tmp_path, monkeypatch):
    """The same two episodes saved through LeRobot's row-by-row embedding and through the
    batched one (the recorder's) give equal data tables and equal stats."""
    record(ENV, 2, tmp_path / "batched", progress=False)
    monkeypatch.setattr(parts, "batched_embedding", contextlib.nullcontext)
    record(ENV, 2, tmp_path / "rows", progress=False)
    assert _tables(tmp_path / "batched") == _tables(tmp_path / "rows")
    stats = [(tmp_path / d / "meta" / "stats.json").read_text() for d in ("batched", "rows")]
    assert stats[0] == stats[1]


@pytest.mark.slow
def test_the_camera_recording_benchmark_runs_short():
    """benchmarks/bench_record_cameras.py, one tiny episode a setting: every setting writes."""
    script = Path(__file__).parents[1] / "benchmarks" / "bench_record_cameras.py"
    args = [sys.executable, str(script), "--episodes", "1", "--workers", "1", "--size", "48", "64"]
    out = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = [line for line in out.stdout.splitlines() if line.startswith("| ") and "---" not in line]
    assert len(rows) == 7  # the header and six settings
    assert all(float(row.split("|")[2]) > 0 for row in rows[1:])


def test_av1_is_refused_for_frames_it_would_crash_on(tmp_path):
    """SVT-AV1 kills the process (SIGFPE) on 24 x 24 frames: refused before anything runs."""
    out = tmp_path / "x"
    with pytest.raises(RecordError, match="libsvtav1 needs frames of at least 32 pixels"):
        record(ENV, 1, out, cameras=("wrist",), image_size=(24, 24), vcodec="libsvtav1")
    assert not out.exists()
