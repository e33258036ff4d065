"""Recording to LeRobot datasets: reload, env equality, metadata, resume, CLI errors, views."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
pytest.importorskip("lerobot", reason="needs the lerobot extra")

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from ec2c_gym.datasets.record import load_episode_metadata, record
from ec2c_gym.datasets.simulate import make_env_and_operator, simulate_episode
from ec2c_gym.datasets.store import STATE_DIR
from ec2c_gym.datasets.training_view import TrainingView
from ec2c_gym.envs.registry import PLUG_BLIND, PLUG_CLEAR

pytestmark = pytest.mark.lerobot

ENV = PLUG_CLEAR
CLI = [sys.executable, "-m", "ec2c_gym.cli", "record"]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rec") / "plug"
    summary = record(ENV, 3, out, part_size=2, progress=False)
    assert summary.episodes == 3 and summary.new_episodes == 3
    return out


def _load(root: Path) -> LeRobotDataset:
    return LeRobotDataset("ec2c/test", root=root, video_backend="pyav")


@pytest.mark.slow
def test_reloads_and_frames_equal_the_env(recorded):
    ds = _load(recorded)
    meta = load_episode_metadata(recorded)
    assert ds.meta.total_episodes == 3 == len(meta)
    assert ds.fps == 60
    env, operator = make_env_and_operator(ENV)
    columns = ds.hf_dataset.with_format("numpy")[:]
    episodes = ds.meta.episodes
    start = 0
    for i, ep_meta in enumerate(meta):
        assert ep_meta["episode_index"] == i
        ref = simulate_episode(env, operator, ep_meta["seed"])
        n = ref["meta"]["steps"]
        assert episodes[i]["length"] == n == ep_meta["steps"]
        assert episodes[i]["dataset_from_index"] == start
        assert episodes[i]["dataset_to_index"] == start + n
        rows = slice(start, start + n)
        assert np.all(columns["episode_index"][rows] == i)
        np.testing.assert_array_equal(columns["frame_index"][rows], np.arange(n))
        for key, src in (
            ("observation.execution", "execution"),
            ("observation.command", "command"),
            ("observation.mismatch", "mismatch"),
            ("observation.state", "state"),
            ("action", "action"),
        ):
            np.testing.assert_array_equal(
                np.stack(columns[key][rows]), ref["frames"][src].astype(np.float32), err_msg=key
            )
        state = np.stack(columns["observation.state"][rows])
        np.testing.assert_array_equal(
            state[:, :7], np.stack(columns["observation.execution"][rows])
        )
        np.testing.assert_array_equal(state[:, 7:], np.stack(columns["observation.command"][rows]))
        # The action is the command: it shows up as the next frame's observed command.
        act = np.stack(columns["action"][rows])
        np.testing.assert_array_equal(act[:-1], np.stack(columns["observation.command"][rows])[1:])
        start += n
    assert ds[0]["task"].startswith("Grasp the two-prong plug")


def test_episode_metadata(recorded):
    meta = load_episode_metadata(recorded)
    seeds = [m["seed"] for m in meta]
    assert seeds == sorted(seeds) and len(set(seeds)) == 3
    for m in meta:
        assert m["success"] is True
        assert m["stages"]["inserted"] is True
        assert m["controller"] == {
            "gain_scale": 1.0,
            "gravcomp_scale": 0.9,
            "command_delay": 0.03,
            "payload_mass": 0.0,
        }
        assert m["object_masses"]["plug_mass"] == pytest.approx(0.04)
        assert m["operator"] == "PlugOperator" and m["operator_settings"] == {}
        assert m["human_model"]["episode"]["seed"] == m["seed"]
        assert "delay_range_s" in m["human_model"]["config"]
    # Each episode's hidden contact parameters, as the env drew them for its seed.
    env = gym.make(PLUG_CLEAR).unwrapped
    for m in meta:
        env.reset(seed=m["seed"])
        assert m["hidden_params"] == pytest.approx(env.hidden_params)
        assert m["hidden_params"]["plug_mass"] != 0.0


def test_training_views(recorded):
    shapes = {"E2E": 7, "E2C": 7, "EC2C": 14, "C2C": 7}
    for io, dim in shapes.items():
        view = TrainingView(recorded, io, obs_history=3, horizon=5, environment_state=True)
        item = view[10]
        assert tuple(item["observation.state"].shape) == (3, dim)
        assert tuple(item["action"].shape) == (5, 7)
        assert view.input_features["observation.state"].shape == (dim,)
        assert view.output_features["action"].shape == (7,)
        assert set(view.stats) >= {"observation.state", "action"}
    raw = _load(recorded).hf_dataset.with_format("numpy")[:]
    e = np.stack(raw["observation.execution"])
    a = np.stack(raw["action"])
    s = np.stack(raw["observation.state"])
    e2e = TrainingView(recorded, "E2E", obs_history=2, horizon=3)[10]
    np.testing.assert_array_equal(e2e["observation.state"].numpy(), e[9:11])
    np.testing.assert_array_equal(e2e["action"].numpy(), e[11:14])  # future execution
    ec2c = TrainingView(recorded, "EC2C", obs_history=2, horizon=3, step=2)[10]
    np.testing.assert_array_equal(ec2c["observation.state"].numpy(), s[[8, 10]])
    # Future commands on the executor's grid: the end of model steps 0, 1, 2 (t + (j+1)s - 1).
    np.testing.assert_array_equal(ec2c["action"].numpy(), a[[11, 13, 15]])
    e2c = TrainingView(recorded, "E2C", obs_history=1, horizon=2)[0]
    assert tuple(e2c["observation.state"].shape) == (7,)  # no command history


@pytest.mark.slow
def test_camera_video_roundtrip(tmp_path):
    out = tmp_path / "cam"
    record(ENV, 1, out, cameras=("wrist",), image_size=(48, 64), progress=False)
    ds = _load(out)
    frame = ds[5]["observation.images.wrist"]
    assert tuple(frame.shape) == (3, 48, 64)
    env, operator = make_env_and_operator(ENV, cameras=("wrist",), image_size=(48, 64))
    ref = simulate_episode(env, operator, load_episode_metadata(out)[0]["seed"])
    image = ref["frames"]["images.wrist"][5].astype(np.float32) / 255.0
    # Lossy H.264 (the recorder's codec): close on average, not equal.
    assert np.abs(frame.permute(1, 2, 0).numpy() - image).mean() < 0.05
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["features"]["observation.images.wrist"]["info"]["video.codec"] == "h264"
    view = TrainingView(out, "EC2C", obs_history=1, horizon=2)
    assert view.input_features["observation.images.wrist"].shape == (3, 48, 64)


@pytest.mark.slow
def test_resume_after_kill_gives_exactly_the_requested_episodes(tmp_path, recorded):
    out = tmp_path / "killed"
    args = [*CLI, "--env", ENV, "--episodes", "3", "--out", str(out), "--part-size", "1"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    state = out / STATE_DIR / "state.json"
    deadline = time.time() + 120
    try:
        while time.time() < deadline:
            if state.exists() and json.loads(state.read_text())["parts"]:
                break
            assert proc.poll() is None, "finished before it could be killed"
            time.sleep(0.05)
        else:
            pytest.fail("no checkpoint within 120 s")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert not (out / "meta" / "ec2c_episodes.jsonl").exists()
    again = subprocess.run(args, capture_output=True, text=True)
    assert again.returncode == 2 and "--resume" in again.stderr
    done = subprocess.run([*args, "--resume"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    ds = _load(out)
    assert ds.meta.total_episodes == 3
    meta = load_episode_metadata(out)
    assert [m["episode_index"] for m in meta] == [0, 1, 2]
    # The same episodes an uninterrupted run records.
    assert [m["seed"] for m in meta] == [m["seed"] for m in load_episode_metadata(recorded)]
    assert ds.meta.total_frames == _load(recorded).meta.total_frames
    assert not any((out / STATE_DIR / "parts").iterdir())


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--env", "EC2C-Nope-v7", "--episodes", "2"], "unknown env"),
        (["--env", ENV, "--episodes", "0"], "positive integer"),
        (["--env", ENV, "--episodes", "2", "--workers", "0"], "positive integer"),
        (["--env", ENV, "--episodes", "2", "--num-envs", "2", "--workers", "2"], "vector env"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, extra, needle):
    out = tmp_path / "x"
    result = subprocess.run([*CLI, *extra, "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and needle in result.stderr
    assert not out.exists()


def _files(root: Path) -> tuple[list, str]:
    """The frames of every data file, in order, and the episode metadata."""
    import pyarrow.parquet as pq

    tables = [pq.read_table(f).to_pylist() for f in sorted((root / "data").rglob("*.parquet"))]
    return tables, (root / "meta" / "ec2c_episodes.jsonl").read_text()


@pytest.mark.slow
def test_a_vector_recording_equals_the_single_env_one(tmp_path, recorded):
    vector = record(ENV, 3, tmp_path / "vec", part_size=2, num_envs=2, progress=False)
    assert vector.seeds == [m["seed"] for m in load_episode_metadata(recorded)]
    assert _files(tmp_path / "vec") == _files(recorded)
    # PlugBlind: episodes fail and end at different ticks, so they finish out of seed order
    # (from seed 27 on v8: seed 29 runs out of time).
    blind = PLUG_BLIND
    single = record(blind, 3, tmp_path / "b1", seed=27, progress=False)
    three = record(blind, 3, tmp_path / "b3", seed=27, num_envs=3, progress=False)
    assert single.tried > 3 and three.seeds == single.seeds
    assert _files(tmp_path / "b3") == _files(tmp_path / "b1")


def test_a_vector_recording_with_cameras_simulates_the_single_env_s_episodes():
    """With cameras, the vector recording's episodes (frames, images, metadata) are those of
    one env at a time, seed for seed."""
    from ec2c_gym.datasets.simulate import make_env_and_operator, simulate_episode, simulate_vector

    spec = {"cameras": ("wrist", "head"), "image_size": (24, 32), "human_model": False}
    env, operator = make_env_and_operator(ENV, **spec)
    single = [simulate_episode(env, operator, seed) for seed in (3, 4, 5)]
    venv, operators = make_env_and_operator(ENV, **spec, num_envs=2)
    episodes = simulate_vector(venv.unwrapped, operators, 3)
    vector = [next(episodes) for _ in range(3)]
    assert [seed for seed, _ in vector] == [3, 4, 5]
    for one, (_, other) in zip(single, vector, strict=True):
        assert one["meta"] == other["meta"] and one["meta"]["camera_every"] == 3
        assert set(one["frames"]) == set(other["frames"]) >= {"images.wrist", "images.head"}
        for key, value in one["frames"].items():
            assert np.array_equal(value, other["frames"][key]), key


@pytest.mark.slow
def test_existing_folder_is_refused(recorded):
    before = sorted(p.name for p in recorded.rglob("*"))
    result = subprocess.run(
        [*CLI, "--env", ENV, "--episodes", "3", "--out", str(recorded)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "already exists" in result.stderr
    assert sorted(p.name for p in recorded.rglob("*")) == before
    other = subprocess.run(
        [
            *CLI,
            "--env",
            ENV,
            "--episodes",
            "3",
            "--out",
            str(recorded),
            "--resume",
            "--cameras",
            "wrist",
        ],
        capture_output=True,
        text=True,
    )
    assert other.returncode == 2 and "other settings" in other.stderr


def test_a_strided_env_window_equals_the_training_view(tmp_path):
    """obs_history=T, history_stride=s in the env sees what TrainingView(obs_history=T, step=s)
    gives a policy trained on the recording: the same rows, the same padding at the start.

    The replay sends the recorded (float32) commands, so its joints differ from the recording's
    by rounding; unquantised encoders keep that difference at rounding size (a quantised reading
    can flip by a count)."""
    t_obs, stride = 4, 3
    exact = {"encoder_resolution": 0.0}
    recorded = tmp_path / "exact"
    record(ENV, 1, recorded, env_kwargs=exact, progress=False)
    view = TrainingView(recorded, "EC2C", obs_history=t_obs, horizon=1, step=stride)
    meta = load_episode_metadata(recorded)[0]
    actions = np.stack(_load(recorded).hf_dataset.with_format("numpy")["action"][: meta["steps"]])
    env = gym.make(ENV, obs_history=t_obs, history_stride=stride, **exact)
    obs, _ = env.reset(seed=meta["seed"])
    for t in range(0, meta["steps"], 7):
        while env.unwrapped._tick < t:  # replay the recorded commands up to frame t
            obs, *_ = env.step(actions[env.unwrapped._tick].astype(np.float64))
        item = view[t]["observation.state"].numpy()
        np.testing.assert_allclose(obs["state"].reshape(t_obs, 14), item, atol=2e-6, err_msg=t)
