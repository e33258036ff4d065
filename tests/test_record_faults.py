"""Fault injection for the recorder: killed or failing at every state transition, it resumes to
exactly the dataset an uninterrupted run makes; one recorder per folder; bad folders exit 2."""

from __future__ import annotations

import importlib
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("lerobot")

import pyarrow.parquet as pq

from ec2c_gym.datasets import store as store_module
from ec2c_gym.datasets.record import RecordError, load_episode_metadata, record
from ec2c_gym.datasets.store import STATE_DIR, Store

record_module = importlib.import_module("ec2c_gym.datasets.record")

ENV = "EC2C-PlugClear-v4"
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


def test_a_full_disk_is_one_line_and_leaves_the_recording_resumable(
    tmp_path, reference, monkeypatch
):
    out = tmp_path / "ds"
    real = record_module._PartWriter.finalize
    calls = {"n": 0}

    def finalize(self, sidecar):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(28, "No space left on device")
        real(self, sidecar)

    monkeypatch.setattr(record_module._PartWriter, "finalize", finalize)
    with pytest.raises(RecordError, match=r"No space left on device.*resumed"):
        record(ENV, 3, out, **KW)
    monkeypatch.undo()
    state = json.loads((out / STATE_DIR / "state.json").read_text())
    assert [p["name"] for p in state["parts"]] == ["part-00000"]
    record(ENV, 3, out, resume=True, **KW)
    _same_dataset(out, reference)
