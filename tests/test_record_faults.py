"""Fault injection for the recorder: killed or failing at every state transition, it resumes to
exactly the dataset an uninterrupted run makes; one recorder per folder; bad folders exit 2; a
refused resume or extension leaves the folder byte for byte as it was."""

from __future__ import annotations

import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("lerobot")

import pyarrow.parquet as pq

from ec2c_gym.datasets import parts as parts_module
from ec2c_gym.datasets import store as store_module
from ec2c_gym.datasets.record import RecordError, load_episode_metadata, record
from ec2c_gym.datasets.store import STATE_DIR, Store
from ec2c_gym.envs.registry import PLUG_BLIND, PLUG_CLEAR

pytestmark = pytest.mark.lerobot

record_module = importlib.import_module("ec2c_gym.datasets.record")
CLI = [sys.executable, "-m", "ec2c_gym.cli", "record"]

ENV = PLUG_CLEAR
KW = {"part_size": 1, "progress": False, "human_model": False}
#: Transitions of a fresh 3-episode recording (part size 1), and of extending 2 to 3 episodes.
FRESH = ["created", "part-finished", "part-listed", "phase-merging", "merged"]
FRESH += ["merge-moved-meta", "merge-moved-data", "phase-complete", "cleaned"]
EXTEND = ["phase-extending", "extend-moved-meta", "extend-moved-data", "phase-recording"]


def _frames(root: Path) -> dict[str, np.ndarray]:
    files = sorted((root / "data").rglob("*.parquet"))
    table = pq.read_table(files[0]) if len(files) == 1 else None
    if table is None:
        import pyarrow as pa

        table = pa.concat_tables([pq.read_table(f) for f in files])
    cols = {}
    for name in table.column_names:
        cols[name] = np.asarray(table.column(name).to_pylist(), dtype=object)
    return cols


def _same_dataset(a: Path, b: Path) -> None:
    ma, mb = load_episode_metadata(a), load_episode_metadata(b)
    assert [m["seed"] for m in ma] == [m["seed"] for m in mb]
    assert [m["episode_index"] for m in ma] == list(range(len(ma)))
    fa, fb = _frames(a), _frames(b)
    assert sorted(fa) == sorted(fb)
    for key in fa:
        assert len(fa[key]) == len(fb[key]), key
        assert all(
            np.array_equal(np.asarray(x), np.asarray(y))
            for x, y in zip(fa[key], fb[key], strict=True)
        ), key
    assert not any((a / STATE_DIR / "parts").iterdir())


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "ds"
    record(ENV, 3, out, **KW)
    return out


class Injected(RuntimeError):
    pass


def _fault_at(name: str, kind: str, occurrence: int = 1):
    seen = {"n": 0}

    def transition(at: str) -> None:
        if at == name:
            seen["n"] += 1
            if seen["n"] == occurrence:
                if kind == "kill":
                    os.kill(os.getpid(), signal.SIGKILL)
                raise Injected(at)

    return transition


def _run_killed(out: Path, episodes: int, name: str, resume: bool) -> None:
    """Record in a subprocess that SIGKILLs itself at transition ``name``."""
    script = textwrap.dedent(
        f"""
        from ec2c_gym.datasets import store
        from ec2c_gym.datasets.record import record
        import os, signal
        def transition(at):
            if at == {name!r}:
                os.kill(os.getpid(), signal.SIGKILL)
        store._transition = transition
        record({ENV!r}, {episodes}, {str(out)!r}, resume={resume}, **{KW!r})
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["raise", "kill"])
@pytest.mark.parametrize("name", FRESH)
def test_fresh_recording_interrupted_at_every_transition_resumes_exactly(
    tmp_path, reference, monkeypatch, name, kind
):
    out = tmp_path / "ds"
    if kind == "kill":
        _run_killed(out, 3, name, resume=False)
    else:
        monkeypatch.setattr(store_module, "_transition", _fault_at(name, kind))
        with pytest.raises(Injected):
            record(ENV, 3, out, **KW)
        monkeypatch.undo()
    record(ENV, 3, out, resume=True, **KW)
    _same_dataset(out, reference)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["raise", "kill"])
@pytest.mark.parametrize("name", EXTEND)
def test_extension_interrupted_at_every_transition_loses_nothing(
    tmp_path, reference, monkeypatch, name, kind
):
    out = tmp_path / "ds"
    record(ENV, 2, out, **KW)
    if kind == "kill":
        _run_killed(out, 3, name, resume=True)
    else:
        monkeypatch.setattr(store_module, "_transition", _fault_at(name, kind))
        with pytest.raises(Injected):
            record(ENV, 3, out, resume=True, **KW)
        monkeypatch.undo()
    record(ENV, 3, out, resume=True, **KW)
    _same_dataset(out, reference)


@pytest.mark.slow
def test_a_second_recorder_is_refused_naming_the_holder(tmp_path):
    out = tmp_path / "ds"
    held = Store(out, {"x": 1}, resume=False)
    try:
        args = [sys.executable, "-m", "ec2c_gym.cli", "record", "--env", ENV, "--episodes", "1"]
        proc = subprocess.run(
            [*args, "--out", str(out), "--resume"], capture_output=True, text=True
        )
        assert proc.returncode == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and f"pid {os.getpid()}" in lines[0], proc.stderr
    finally:
        held.close()


def test_corrupt_state_and_unusable_folders_give_one_line_errors(tmp_path):
    out = tmp_path / "ds"
    record(ENV, 1, out, **KW)
    (out / STATE_DIR / "state.json").write_text("{not json")
    with pytest.raises(RecordError, match="corrupt"):
        record(ENV, 2, out, resume=True, **KW)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(RecordError, match="cannot use"):
        record(ENV, 1, blocker / "ds", **KW)


def test_a_permission_error_is_one_line(tmp_path, monkeypatch):
    def denied(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied")

    # As root the file system lets everything through, so the refusal is simulated.
    monkeypatch.setattr(Path, "mkdir", denied)
    with pytest.raises(RecordError, match=r"cannot use .*Permission denied"):
        record(ENV, 1, tmp_path / "ds", **KW)


@pytest.mark.slow
def test_a_full_disk_is_one_line_and_leaves_the_recording_resumable(
    tmp_path, reference, monkeypatch
):
    out = tmp_path / "ds"
    real = parts_module.PartWriter.finalize
    calls = {"n": 0}

    def finalize(self):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(28, "No space left on device")
        real(self)

    monkeypatch.setattr(parts_module.PartWriter, "finalize", finalize)
    with pytest.raises(RecordError, match=r"No space left on device.*resumed"):
        record(ENV, 3, out, **KW)
    monkeypatch.undo()
    state = json.loads((out / STATE_DIR / "state.json").read_text())
    assert [p["name"] for p in state["parts"]] == ["part-00000"]
    record(ENV, 3, out, resume=True, **KW)
    _same_dataset(out, reference)


# ---------------------------------------------------------------------- refused before any move
def _snapshot(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root`` with its bytes (None for a folder)."""
    return {
        str(p.relative_to(root)): None if p.is_dir() else p.read_bytes()
        for p in sorted(root.rglob("*"))
    }


def _edit_info(root: Path, change) -> None:
    path = root / "meta" / "info.json"
    info = json.loads(path.read_text())
    change(info)
    path.write_text(json.dumps(info, indent=4))


def _drop_sidecar(root: Path) -> None:
    (root / "meta" / "ec2c_episodes.jsonl").unlink()


def _short_sidecar(root: Path) -> None:
    path = root / "meta" / "ec2c_episodes.jsonl"
    path.write_text("".join(path.read_text().splitlines(keepends=True)[:-1]))


def _other_fps(root: Path) -> None:
    _edit_info(root, lambda info: info.update(fps=30))


def _other_features(root: Path) -> None:
    def change(info):
        info["features"]["observation.environment_state"]["shape"] = [1]

    _edit_info(root, change)


def _lost_data(root: Path) -> None:
    for path in (root / "data").rglob("*.parquet"):
        path.unlink()


#: (how the finished 3-episode folder is changed, extra CLI arguments, what the error says,
#: whether LeRobot loads the changed folder)
REFUSALS = {
    "sidecar-missing": (_drop_sidecar, [], "ec2c_episodes.jsonl is missing", True),
    "sidecar-short": (_short_sidecar, [], "lists 2 episodes", True),
    "other-fps": (_other_fps, [], "30 fps", True),
    "other-features": (_other_features, [], "features differ", False),
    "data-lost": (_lost_data, [], "is missing", False),
    "other-env": (None, ["--env", PLUG_BLIND], "other settings (env_id)", True),
    "other-cameras": (None, ["--cameras", "wrist"], "other settings (camera_fps, cameras)", True),
}


#: The lost sidecar stays in the development loop; the others run with the slow tests.
FAST_REFUSAL = "sidecar-missing"


@pytest.mark.parametrize(
    "case",
    [c if c == FAST_REFUSAL else pytest.param(c, marks=pytest.mark.slow) for c in REFUSALS],
)
def test_a_refused_extension_leaves_the_dataset_exactly_as_it_was(tmp_path, reference, case):
    """``--resume --episodes 5`` on a finished 3-episode folder that cannot be extended: one
    line, exit 2, nothing moved or written (file list and bytes), LeRobot still loads it, and
    a second ``--resume`` is refused the same way."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    change, extra, needle, loads = REFUSALS[case]
    out = tmp_path / "ds"
    shutil.copytree(reference, out)
    if change is not None:
        change(out)
    before = _snapshot(out)
    args = [*CLI, "--env", ENV, "--episodes", "5", "--out", str(out), "--resume"]
    args += ["--part-size", "1", "--no-human-model", *extra]  # the reference's settings
    errors = []
    for _ in range(2):
        proc = subprocess.run(args, capture_output=True, text=True)
        assert proc.returncode == 2, proc.stderr[-2000:]
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0], proc.stderr
        errors.append(lines[0])
        assert _snapshot(out) == before
    assert errors[0] == errors[1]
    if loads:
        ds = LeRobotDataset("ec2c/test", root=out, video_backend="pyav")
        assert ds.meta.total_episodes == 3
        assert _snapshot(out) == before


def test_a_refused_resume_of_an_unfinished_recording_changes_nothing(tmp_path, monkeypatch):
    """More episodes recorded than asked for: refused before the recovery deletes anything."""
    out = tmp_path / "ds"
    monkeypatch.setattr(store_module, "_transition", _fault_at("part-listed", "raise", 2))
    with pytest.raises(Injected):
        record(ENV, 3, out, **KW)
    monkeypatch.undo()
    (out / STATE_DIR / "parts" / "part-00009").mkdir()  # as a killed run leaves it
    before = _snapshot(out)
    with pytest.raises(RecordError, match="already holds 2 episodes, more than the 1"):
        record(ENV, 1, out, resume=True, **KW)
    assert _snapshot(out) == before


def test_camera_extensions_check_the_video_codec_before_moving(tmp_path):
    """An extension in another codec (or an encoder LeRobot does not know) is refused before
    anything moves; one in the same codec extends."""
    out = tmp_path / "cam"
    kw = {**KW, "cameras": ("wrist",), "image_size": (48, 64)}
    record(ENV, 1, out, **kw)
    before = _snapshot(out)
    with pytest.raises(RecordError, match="its videos are h264, this recording writes av1"):
        record(ENV, 2, out, resume=True, vcodec="libsvtav1", **kw)
    with pytest.raises(RecordError, match="Invalid vcodec"):
        record(ENV, 2, out, resume=True, vcodec="libx264", **kw)
    assert _snapshot(out) == before
    assert record(ENV, 2, out, resume=True, **kw).new_episodes == 1
    assert [m["episode_index"] for m in load_episode_metadata(out)] == [0, 1]
