"""Live teleoperation: devices, the live operator, the session's events, recording a person's
episodes and training on them, the command line; the viewer under a virtual display."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from cli_run import run_cli

from ec2c_gym.datasets.record_live import teleop_episodes
from ec2c_gym.envs.episode import run_episode
from ec2c_gym.envs.registry import MICROWAVE, PLUG_CLEAR, TOSS, WIPE
from ec2c_gym.operators import make_operator
from ec2c_gym.teleop.devices import ScriptedDevice, make_device
from ec2c_gym.teleop.live import LiveOperator, script_from_commands


def _env(env_id=PLUG_CLEAR):
    return gym.make(env_id, obs_mode="EC", obs_history=1)


def test_a_scripted_device_holds_each_state_and_sends_each_event_once():
    device = ScriptedDevice(
        [{"t": 0.0, "twist": [1, 0, 0, 0, 0, 0]}, {"t": 0.5, "gripper": -1, "events": ["save"]}]
    )
    assert device.read(0.2).twist[0] == 1.0 and not device.read(0.3).events
    late = device.read(0.6)
    assert late.gripper == -1.0 and late.twist[0] == 0.0 and late.events == {"save"}
    assert not device.read(0.7).events
    device.rewind()
    assert device.read(1.0).events == {"save"}


@pytest.mark.parametrize(
    ("lines", "match"),
    [
        ([], "at least one line"),
        ([{"t": 1.0}, {"t": 0.5}], "time order"),
        ([{"t": 0, "twist": [2, 0, 0, 0, 0, 0]}], r"\[-1, 1\]"),
        ([{"t": 0, "twist": [0, 0]}], "6 numbers"),
        ([{"t": 0, "events": ["explode"]}], "events must be among"),
        ([{"twist": [0] * 6}], "time 't'"),
    ],
)
def test_a_bad_device_script_is_a_value_error_naming_the_line(lines, match):
    with pytest.raises(ValueError, match=match):
        ScriptedDevice(lines)


def test_an_unreadable_script_or_unknown_device_is_a_value_error(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text("{not json\n")
    with pytest.raises(ValueError, match="cannot read the device script"):
        make_device(f"script:{bad}")
    with pytest.raises(ValueError, match="known: keyboard, gamepad"):
        make_device("joystick9000")


def test_the_keyboard_layout_holds_keys_and_sends_events_once():
    from types import SimpleNamespace

    from ec2c_gym.teleop.devices import KeyboardDevice, _key_name

    kb = KeyboardDevice(listen=False)
    for key in ("up", "shift_r", "ctrl_l", "s", "a"):
        kb.press(key)
    first = kb.read(0.0)
    assert first.twist == (0.0, -1.0, 1.0, 0.0, 0.0, 0.0) and first.gripper == -1.0
    assert first.events == {"save", "switch_arm"} and not kb.read(0.1).events
    kb.release("up")
    assert kb.read(0.2).twist[1] == 0.0 and kb.read(0.2).twist[2] == 1.0
    # pynput's keys: a character key by its character, a special key by its name.
    assert _key_name(SimpleNamespace(char="S")) == "s"
    assert _key_name(SimpleNamespace(char=None, name="shift_r")) == "shift_r"


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Xvfb (docs/teleop.md)")
def test_the_keyboard_reads_real_key_presses_on_a_virtual_display(tmp_path):
    probe = tmp_path / "keys.py"
    probe.write_text(_KEY_PROBE)
    proc = subprocess.run(
        ["xvfb-run", "-a", sys.executable, str(probe)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    held, after = proc.stdout.strip().splitlines()[-2:]
    assert held == "(0.0, -1.0, 0.0, 0.0, 0.0, 0.0) 0.0"
    assert after == "(0.0, 0.0, 0.0, 0.0, 0.0, 0.0) ['save']"


_KEY_PROBE = """
import time
from pynput import keyboard
from ec2c_gym.teleop.devices import make_device

kb = make_device("keyboard")
typist = keyboard.Controller()  # synthetic presses through the X server (XTest)
typist.press(keyboard.Key.up)
time.sleep(0.3)
state = kb.read(0.0)
print(state.twist, state.gripper)
typist.release(keyboard.Key.up)
typist.press("s")
typist.release("s")
time.sleep(0.3)
state = kb.read(0.0)
print(state.twist, sorted(state.events))
kb.close()
"""


class _FakeGamepad:
    """LeRobot's end-effector teleoperator interface, as its gamepad answers it."""

    def __init__(self, action, events):
        self.action, self.events, self.connected = action, events, False

    def connect(self):
        self.connected = True

    def get_action(self):
        return self.action

    def get_teleop_events(self):
        return self.events

    def disconnect(self):
        self.connected = False


def test_lerobots_teleoperators_map_to_twist_gripper_and_events():
    from lerobot.teleoperators.utils import TeleopEvents

    from ec2c_gym.teleop.devices import LeRobotDevice

    action = {"delta_x": 0.5, "delta_y": -2.0, "delta_z": 0.0, "gripper": 0.0}  # 0: close
    events = {TeleopEvents.SUCCESS: True, TeleopEvents.TERMINATE_EPISODE: True}
    pad = _FakeGamepad(action, events)
    device = LeRobotDevice(pad, "gamepad")
    state = device.read(0.0)
    assert pad.connected and state.twist == (0.5, -1.0, 0.0, 0.0, 0.0, 0.0)
    assert state.gripper == -1.0 and state.events == {"save"}  # a success ends as a save
    pad.events = {TeleopEvents.RERECORD_EPISODE: True, TeleopEvents.TERMINATE_EPISODE: True}
    assert device.read(0.1).events == {"discard", "quit"}
    device.close()
    assert not pad.connected


def test_the_spacemouse_reads_six_axes_and_its_buttons(monkeypatch):
    from types import SimpleNamespace

    from ec2c_gym.teleop.devices import SpaceMouseDevice

    reading = SimpleNamespace(x=0.2, y=-0.4, z=1.5, roll=0.0, pitch=0.1, yaw=-0.3, buttons=[0, 1])
    fake = SimpleNamespace(open=lambda: True, read=lambda: reading, close=lambda: None)
    monkeypatch.setitem(sys.modules, "pyspacemouse", fake)
    state = SpaceMouseDevice().read(0.0)
    assert state.twist == (0.2, -0.4, 1.0, 0.0, 0.1, -0.3) and state.gripper == 1.0
    monkeypatch.setitem(sys.modules, "pyspacemouse", SimpleNamespace(open=lambda: False))
    with pytest.raises(ValueError, match="no SpaceMouse found"):
        SpaceMouseDevice()
    monkeypatch.setitem(sys.modules, "pyspacemouse", None)  # not installed
    with pytest.raises(ValueError, match="pip install pyspacemouse"):
        SpaceMouseDevice()


def test_a_full_deflection_moves_the_command_at_the_set_speed():
    env = _env()
    op = LiveOperator(ScriptedDevice([{"t": 0, "twist": [1, 0, -0.5, 0, 0, 0], "gripper": -1}]))
    obs, info = env.reset(seed=0)
    op.reset(env, obs, info)
    start = info["command"].copy()
    for _ in range(60):
        obs, _, _, _, info = env.step(op(obs, info))
    moved = info["command"] - start
    np.testing.assert_allclose(moved[:3], [0.15, 0.0, -0.075], atol=1e-9)
    assert moved[6] == pytest.approx(-min(start[6], 0.12), abs=1e-9)  # closing at 0.12 m/s


class _Clocked:
    """A scripted device whose time runs on while the operator waits (one tick an idle)."""

    name = "clocked"

    def __init__(self, script):
        self.device, self.waited = ScriptedDevice(script), 0

    def read(self, t):
        return self.device.read(self.waited / 60)

    def idle(self):
        self.waited += 1

    def close(self):
        pass


@pytest.mark.parametrize(
    "script",
    [
        [{"t": 0}, {"t": 0.5, "events": ["start"]}],
        [{"t": 0}, {"t": 0.5, "twist": [0, 0, 1, 0, 0, 0]}],
    ],
)
def test_a_waiting_session_starts_on_the_start_event_or_the_first_input(script):
    device = _Clocked(script)
    op = LiveOperator(device, wait_for_start=True)
    op.idle = device.idle
    env = _env()
    obs, info = env.reset(seed=0)
    op.reset(env, obs, info)
    op(obs, info)
    assert device.waited == 30 and op.ticks == 1  # 0.5 s of waiting, then one tick


def test_switch_arm_drives_the_other_arm_and_the_first_holds():
    env = _env(MICROWAVE)
    script = [{"t": 0, "twist": [0, 0, 1, 0, 0, 0]}, {"t": 0.25, "events": ["switch_arm"]}]
    script.append({"t": 0.26, "twist": [0, 0, 1, 0, 0, 0]})
    op = LiveOperator(ScriptedDevice(script))
    obs, info = env.reset(seed=0)
    op.reset(env, obs, info)
    start = info["command"].copy()
    for _ in range(60):
        obs, _, _, _, info = env.step(op(obs, info))
    rise = info["command"][[2, 9]] - start[[2, 9]]
    assert rise[0] == pytest.approx(0.15 * 16 / 60, abs=0.003)  # until the switch
    assert rise[1] == pytest.approx(0.15 * 44 / 60, abs=0.003)


class _OneScriptAnEpisode:
    """A device playing a different script each episode (rewind moves to the next)."""

    name = "episodes"

    def __init__(self, *scripts):
        self.devices = [ScriptedDevice(s) for s in scripts]
        self.i = -1

    def rewind(self):
        self.i += 1

    def read(self, t):
        return self.devices[self.i].read(t)

    def close(self):
        pass


def test_discard_drops_an_episode_reset_restarts_its_seed_and_quit_ends():
    device = _OneScriptAnEpisode(
        *([{"t": 0.05, "events": [e]}] for e in ("discard", "reset", "save", "quit"))
    )
    saved = list(teleop_episodes(_env(), LiveOperator(device), 5, viewer=False))
    # 5 discarded, 6 reset and played again, then saved; 7 quit: nothing more.
    assert [seed for seed, _ in saved] == [6]
    meta = saved[0][1]["meta"]
    assert meta["operator_stats"] == {"ended_by": "save"} and meta["steps"] == 4
    assert device.i == 3


def _replay_script(env_id: str, seed: int, op: LiveOperator) -> list[dict]:
    """The scripted operator's commands of ``seed`` as a device script for ``op``'s mapping."""
    env = _env(env_id)
    commands = []
    out = run_episode(
        env,
        make_operator(env_id),
        seed,
        on_step=lambda o, i, a, n, ni: commands.append(ni["command"]),
    )
    assert out.success
    op.reset(env, None, out.first_info)
    return script_from_commands(np.array(commands), out.first_info["command"], op, 1 / 60)


@pytest.mark.slow
@pytest.mark.lerobot
@pytest.mark.parametrize("env_id", [PLUG_CLEAR, WIPE])
def test_a_person_at_a_device_records_episodes_that_train_a_policy(tmp_path, env_id):
    from ec2c_gym.datasets.record import load_episode_metadata
    from ec2c_gym.datasets.record_live import record_teleop

    script = tmp_path / "person.jsonl"
    lines = _replay_script(env_id, 0, LiveOperator(ScriptedDevice([{"t": 0}]), speed=0.6, turn=3))
    script.write_text("\n".join(json.dumps(line) for line in lines) + "\n")
    out = tmp_path / "human"
    fast = {"viewer": False, "speed": 0.6, "turn": 3.0}
    summary = record_teleop(env_id, make_device(f"script:{script}"), out, 1, **fast)
    assert summary.episodes == 1 and summary.successes == 1
    # A resume continues after the kept seed; the same script replays on seed 1.
    summary = record_teleop(env_id, make_device(f"script:{script}"), out, 2, **fast, resume=True)
    meta = load_episode_metadata(out)
    assert [m["seed"] for m in meta] == [0, 1] and meta[0]["success"]
    assert all(m["operator"] == "LiveOperator" and m["operator_settings"]["human"] for m in meta)
    assert meta[0]["operator_settings"]["device"] == "script"
    train = subprocess.run(
        [sys.executable, "-m", "ec2c_gym.cli", "train", "--dataset", str(out), "--io", "EC2C",
         "--steps", "20", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, env={**os.environ, "HF_HUB_OFFLINE": "1"},
    )  # fmt: skip
    assert train.returncode == 0, train.stderr[-2000:]


def test_the_command_line_runs_a_scripted_session_and_refuses_bad_devices(tmp_path):
    script = tmp_path / "s.jsonl"
    script.write_text('{"t": 0, "twist": [0, 0, 0.2, 0, 0, 0]}\n{"t": 0.1, "events": ["save"]}\n')
    ok = run_cli("teleop", "--env", TOSS, "--device", f"script:{script}", "--no-viewer")
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.count("seed ") == 10 and "seed 0: failure, 7 ticks" in ok.stdout
    for device in ("nope", f"script:{tmp_path / 'missing.jsonl'}"):
        bad = run_cli("teleop", "--env", TOSS, "--device", device, "--no-viewer")
        lines = bad.stderr.strip().splitlines()
        assert bad.returncode == 2 and len(lines) == 1 and "teleop:" in lines[0]


@pytest.mark.slow
@pytest.mark.lerobot
@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Xvfb (docs/teleop.md)")
def test_the_viewer_draws_a_recorded_session_in_real_time_on_a_virtual_display(tmp_path):
    from ec2c_gym.datasets.record import load_episode_metadata

    script = tmp_path / "s.jsonl"
    script.write_text('{"t": 0, "twist": [0.5, 0, 0, 0, 0, 0]}\n{"t": 1.5, "events": ["save"]}\n')
    probe = tmp_path / "probe.py"
    probe.write_text(_VIEWER_PROBE)
    proc = subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", sys.executable, str(probe),
         str(script), str(tmp_path / "ds"), str(tmp_path / "shot.png")],
        capture_output=True, text=True, timeout=300, env={**os.environ, "MUJOCO_GL": "glfw"},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    # At most a frame a tick, dropping some rather than fall behind, never faster than real
    # time (the frame rate itself is a benchmark's: benchmarks/bench_teleop.py).
    assert 30 <= report["frames"] <= 91 and report["wall_s"] >= 1.5 - 2 / 30
    (meta,) = load_episode_metadata(tmp_path / "ds")
    assert meta["operator_stats"] == {"ended_by": "save"} and meta["steps"] == 91
    # The screenshot holds the scene, not an empty screen.
    import imageio.v3 as iio

    shot = iio.imread(tmp_path / "shot.png")
    assert shot.std() > 10 and len(np.unique(shot.reshape(-1, shot.shape[-1]), axis=0)) > 100


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Xvfb (docs/teleop.md)")
def test_the_docs_headless_recipe_runs_as_written(tmp_path):
    from readme_blocks import doc_blocks

    (recipe,) = doc_blocks("bash", "xvfb-run -a -s")
    (tmp_path / "person.jsonl").write_text('{"t": 0}\n{"t": 0.2, "events": ["quit"]}\n')
    proc = subprocess.run(
        recipe, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=300,
        env={**os.environ, "MUJOCO_GL": "glfw"},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout == ""  # quit before anything was saved


_VIEWER_PROBE = """
import json, os, sys, time
from PIL import ImageGrab
from ec2c_gym.datasets.record_live import record_teleop
from ec2c_gym.envs.registry import PLUG_CLEAR
from ec2c_gym.teleop.devices import ScriptedDevice
from ec2c_gym.teleop.live import Viewer

views = []


class ShotViewer(Viewer):
    def __call__(self, *args):
        super().__call__(*args)
        if len(self.frames) == 20 and not os.path.exists(sys.argv[3]):  # mid-session
            ImageGrab.grab(xdisplay=os.environ["DISPLAY"]).save(sys.argv[3])


def viewer(env, op):
    views.append(ShotViewer(env, op))
    return views[-1]


t0 = time.perf_counter()
record_teleop(PLUG_CLEAR, ScriptedDevice(sys.argv[1]), sys.argv[2], 1, viewer=viewer)
frames = views[0].frames
print(json.dumps({
    "frames": len(frames),
    "wall_s": frames[-1] - frames[0] + 1 / 60,
    "fps": (len(frames) - 1) / (frames[-1] - frames[0]),
    "sync_ms_max": 1000 * max(views[0].lags),
    "sync_ms_mean": 1000 * sum(views[0].lags) / len(views[0].lags),
}))
"""
