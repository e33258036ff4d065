"""The recorder's on-disk state: a crash-safe state machine over checkpoint parts.

:class:`Store` opens a recording's output folder ``out`` (refusing an existing one without
``resume``, or one that is not a recording) and holds an exclusive ``flock`` on
``out/.ec2c_record/lock`` (holding its pid) while open; a second recorder is refused. Its state,
``.ec2c_record/state.json``, is always replaced atomically (:func:`write_json_atomic`), and its
``phase`` (:data:`PHASES`: recording, extending, merging, complete) says what the parts under
``.ec2c_record/parts/``, ``.ec2c_record/merged/`` and the dataset's :data:`DATASET_DIRS` mean.
Every transition writes the new state before the file moves it describes and every move is
idempotent, so a recorder killed anywhere resumes without losing or duplicating an episode.
:meth:`Store.check` refuses a request before anything changes (the folder, lock file included,
is left as it was); only then does :meth:`Store.recover` move or delete. Refusals and disk
errors raise the recorder's one-line ``RecordError``. :func:`_transition` marks each transition
(a no-op the fault-injection tests replace). Layout and phases: ``docs/datasets.md``.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ec2c_gym.datasets.merge import aggregate_recordings
from ec2c_gym.datasets.parts import EPISODES_SIDECAR, fail, remove, sidecar_of

#: Folder (inside the output folder) that holds the recorder's own state and the parts.
STATE_DIR = ".ec2c_record"
#: The finished dataset's folders.
DATASET_DIRS = ("meta", "data", "videos")
PHASES = ("recording", "extending", "merging", "complete")


def _transition(name: str) -> None:
    """A state transition of the recorder (see the module docstring)."""


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_json_atomic(path: Path, data: Any) -> None:
    """Replace ``path`` with ``data`` as JSON so that a crash leaves the old or the new file."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w") as f:
        f.write(json.dumps(data, indent=1))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _move(src: Path, dst: Path) -> None:
    """Move ``src`` to ``dst`` unless that was done already (idempotent)."""
    if src.exists():
        if dst.exists():
            shutil.rmtree(dst) if dst.is_dir() else dst.unlink()
        os.replace(src, dst)


class Store:
    """The output folder of one recording, locked for this process while it is open."""

    def __init__(self, out: Path, settings: dict[str, Any], resume: bool) -> None:
        self.out = out
        self.dir = out / STATE_DIR
        self.parts_dir = self.dir / "parts"
        self.merged = self.dir / "merged"
        self.state_path = self.dir / "state.json"
        self._lock_fd: int | None = None
        if out.exists() and not resume:
            raise fail(f"{out} already exists; pass --resume to continue that recording")
        if out.exists() and not self.state_path.exists():
            raise fail(f"{out} exists but is not an ec2c-gym recording (no {STATE_DIR}/)")
        fresh = not out.exists()
        try:
            self.dir.mkdir(parents=True, exist_ok=not fresh)
            self._lock()
            if fresh:
                self.parts_dir.mkdir()
                self.state: dict[str, Any] = {
                    "settings": settings,
                    "phase": "recording",
                    "parts": [],
                    "episodes": 0,
                }
                self.save()
                _transition("created")
            else:
                self.state = self._load(settings)
        except FileExistsError:
            self.close()
            raise fail(f"{out} already exists; pass --resume to continue that recording") from None
        except OSError as exc:
            self.close()
            raise fail(f"cannot use {out}: {exc.strerror or exc}") from None
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ lock and state
    def _lock(self) -> None:
        fd = os.open(self.dir / "lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise fail(
                    f"{self.out} is being recorded by another process (pid {holder})"
                ) from None
            raise
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._lock_fd = fd

    def close(self) -> None:
        """Release the lock (and empty the lock file, as it was before this run)."""
        if self._lock_fd is not None:
            try:
                os.ftruncate(self._lock_fd, 0)
            except OSError:
                pass
            os.close(self._lock_fd)
            self._lock_fd = None

    def _load(self, settings: dict[str, Any]) -> dict[str, Any]:
        try:
            state = json.loads(self.state_path.read_text())
            if "phase" not in state:  # written before phases existed
                state["phase"] = "complete" if state.get("complete") else "recording"
            ok = state["phase"] in PHASES and isinstance(state["parts"], list)
            ok = ok and all({"name", "episodes", "next_seed"} <= set(p) for p in state["parts"])
        except (ValueError, KeyError, TypeError, AttributeError):
            ok = False
        if not ok:
            raise fail(f"{self.state_path} is corrupt; delete {self.out} to record again")
        if state["settings"] != json.loads(json.dumps(settings)):
            diff = sorted(k for k in settings if state["settings"].get(k) != settings[k])
            raise fail(
                f"{self.out} was recorded with other settings ({', '.join(diff)}); cannot resume"
            )
        return state

    def save(self) -> None:
        write_json_atomic(self.state_path, self.state)

    def _set_phase(self, phase: str, **changes: Any) -> None:
        self.state.update(changes, phase=phase)
        self.save()
        _transition(f"phase-{phase}")

    @property
    def phase(self) -> str:
        return self.state["phase"]

    @property
    def parts(self) -> list[dict[str, Any]]:
        return self.state["parts"]

    @property
    def done(self) -> int:
        """Episodes recorded so far (finished parts, or the finished dataset)."""
        if self.phase == "complete":
            return int(self.state["episodes"])
        return sum(p["episodes"] for p in self.parts)

    def next_seed(self, first: int) -> int:
        if self.phase == "complete":
            return int(self.state["next_seed"])
        return self.parts[-1]["next_seed"] if self.parts else first

    # ------------------------------------------------------------------ refusal and recovery
    def check(self, episodes: int, check_dataset: Callable[[Path, int], None]) -> None:
        """Refuse (:class:`RecordError`) a request for ``episodes`` that cannot be done, before
        anything is moved: more episodes recorded than requested, a dataset outside any phase,
        or a finished dataset to extend that ``check_dataset(out, episodes)`` refuses."""
        if self.phase == "complete":
            if episodes > self.done:
                check_dataset(self.out, self.done)
            return
        if self.done > episodes:
            raise fail(
                f"{self.out} already holds {self.done} episodes, more than the {episodes} requested"
            )
        leftovers = [sub for sub in DATASET_DIRS if (self.out / sub).exists()]
        if self.phase == "recording" and leftovers:
            raise fail(f"{self.out} holds {', '.join(leftovers)} outside any recording phase")

    def recover(self) -> None:
        """Bring the folder to a consistent state after whatever ended the last run."""
        if self.phase == "extending":
            self._finish_extension()
        if self.phase == "merging":
            # Derived from the finished parts: rebuilt by the next merge.
            for sub in DATASET_DIRS:
                remove(self.out / sub)
            remove(self.merged)
            self._set_phase("recording")
        if self.phase == "recording":
            listed = {p["name"] for p in self.parts}
            self.parts_dir.mkdir(exist_ok=True)
            for path in self.parts_dir.iterdir():
                if path.name.removesuffix(".jsonl") not in listed:
                    remove(path)  # a part a killed run left unfinished
            remove(self.merged)
        if self.phase == "complete":
            self._clean_up()

    def extend(self) -> None:
        """Make the finished dataset the first part of a longer recording."""
        base = "part-00000"
        part = {"name": base, "episodes": self.state["episodes"], "next_seed": self.next_seed(0)}
        self._set_phase("extending", parts=[part])
        self._finish_extension()

    def _finish_extension(self) -> None:
        base = self.parts_dir / self.parts[0]["name"]
        base.mkdir(parents=True, exist_ok=True)
        for sub in DATASET_DIRS:
            _move(self.out / sub, base / sub)
            _transition(f"extend-moved-{sub}")
        _move(base / EPISODES_SIDECAR, sidecar_of(base))
        self._set_phase("recording")

    # ------------------------------------------------------------------ parts and merge
    def part_path(self) -> Path:
        """Where the next part is written."""
        return self.parts_dir / f"part-{len(self.parts):05d}"

    def add_part(self, root: Path, episodes: int, next_seed: int) -> None:
        """List a finished part (LeRobot finalized it, its sidecar is written)."""
        _transition("part-finished")
        self.parts.append({"name": root.name, "episodes": episodes, "next_seed": next_seed})
        self.save()
        _transition("part-listed")

    def finish_part(self, part: Any, next_seed: int) -> None:
        """Finalize a written part (a :class:`~ec2c_gym.datasets.parts.PartWriter`) and list it
        (:meth:`add_part`): what a recording does once a part holds its episodes."""
        part.finalize()
        self.add_part(part.root, len(part.meta), next_seed)

    def merge(self, repo_id: str) -> None:
        """Merge the finished parts into the dataset with LeRobot's ``aggregate_datasets``."""

        self._set_phase("merging")
        names = [p["name"] for p in self.parts]
        episodes = aggregate_recordings(
            [self.parts_dir / n for n in names],
            [sidecar_of(self.parts_dir / n) for n in names],
            [f"{repo_id}-{n}" for n in names],
            repo_id,
            self.merged,
        )
        _transition("merged")
        for sub in DATASET_DIRS:
            _move(self.merged / sub, self.out / sub)
            _transition(f"merge-moved-{sub}")
        self._set_phase(
            "complete", episodes=episodes, next_seed=self.parts[-1]["next_seed"], parts=[]
        )
        self._clean_up()

    def _clean_up(self) -> None:
        if self.parts_dir.exists():
            for path in self.parts_dir.iterdir():
                remove(path)
        self.parts_dir.mkdir(exist_ok=True)
        remove(self.merged)
        _transition("cleaned")
