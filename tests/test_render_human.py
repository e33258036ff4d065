"""``render_mode="human"``: MuJoCo's viewer with the overlay, in real time, on a virtual display;
``ec2c-gym eval --render`` watches a policy; without a display, one clear refusal."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import gymnasium as gym
import pytest

import ec2c_gym  # noqa: F401
from ec2c_gym.cli import main
from ec2c_gym.envs.registry import MICROWAVE, PLUG_CLEAR
from ec2c_gym.envs.viewer import overlay

ENV = PLUG_CLEAR
XVFB = pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Xvfb (docs/teleop.md)")


def _xvfb(*argv: str, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "glfw", "HF_HUB_OFFLINE": "1"}
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", *argv]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)


def test_the_overlay_names_time_stages_mismatch_and_force_per_arm():
    env = gym.make(MICROWAVE)
    _, info = env.reset(seed=0)
    labels, values = overlay(1.25, info, 2)
    assert labels == [
        "time", "stages", "C - E (mm) (0)", "force (N) (0)", "C - E (mm) (1)", "force (N) (1)"
    ]  # fmt: skip
    assert values[0] == "1.2 s" and values[1] == "-" and len(values[2].split()) == 3


def test_without_a_display_human_rendering_is_refused_in_one_line(monkeypatch, capsys, tmp_path):
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is Linux's DISPLAY")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="needs a display"):
        gym.make(ENV, render_mode="human")
    pytest.importorskip("torch", reason="needs the lerobot extra")
    with pytest.raises(SystemExit) as exit_:
        main(["eval", "--policy", str(tmp_path / "run"), "--render", "--out", str(tmp_path / "o")])
    assert exit_.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "needs a display" in lines[0]
    assert not (tmp_path / "o").exists()


_PROBE = """
import json, sys, time
import gymnasium as gym
import ec2c_gym
from ec2c_gym.envs.registry import PLUG_CLEAR

env = gym.make(PLUG_CLEAR, render_mode="human")
obs, info = env.reset(seed=0)
t0 = time.perf_counter()
for _ in range(60):
    obs, *_ , info = env.step(info["command"])
wall = time.perf_counter() - t0
view = env.unwrapped._view
print(json.dumps({"wall_s": wall, "frames": len(view.frames), "render": env.render()}))
env.close()
"""


@XVFB
def test_human_rendering_draws_every_tick_in_real_time_on_a_virtual_display(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(_PROBE)
    proc = _xvfb(sys.executable, str(probe))
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    # At most a frame a tick, dropping some rather than fall behind, never faster than real
    # time (60 ticks at 60 Hz); how fast the window draws is the machine's.
    assert 10 <= out["frames"] <= 60 and out["wall_s"] >= 1.0 - 2 / 30, out
    assert out["render"] is None


@XVFB
@pytest.mark.slow
@pytest.mark.lerobot
def test_eval_render_watches_a_policy_in_the_viewer(tmp_path):
    from ec2c_gym.datasets.record import record
    from ec2c_gym.policies.train import train

    data = tmp_path / "demos"
    record(ENV, 2, data, progress=False)
    train(data, "EC2C", tmp_path / "run", steps=4, eval_every=2, progress=False)
    cli = [sys.executable, "-m", "ec2c_gym.cli", "eval", "--policy", str(tmp_path / "run")]
    proc = _xvfb(*cli, "--episodes", "1", "--render", "--out", str(tmp_path / "ev"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((tmp_path / "ev" / "eval.json").read_text())
    assert summary["success"]["n"] == 1
