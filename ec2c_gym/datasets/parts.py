"""A recording's checkpoint part: what it is, how it is written, and what can become one.

* A part is a LeRobot dataset at ``<parts>/<name>/`` (features :func:`dataset_features`, at
  :data:`FPS`) written by :class:`PartWriter` through LeRobot's own API, with its episodes'
  metadata lines in the sidecar ``<parts>/<name>.jsonl`` (:func:`sidecar_of`); a finished
  recording keeps them in :data:`EPISODES_SIDECAR`.
* :func:`write_kept` is the one simulate-keep-write loop: the local recorder
  (:mod:`ec2c_gym.datasets.record`) and each Ray task (:mod:`ec2c_gym.datasets.record_ray`)
  feed it episodes in seed order and it writes the kept ones into parts.
* :func:`check_first_part` says whether a finished recording can become the first part of a
  longer one; it only reads, so a refusal leaves the folder as it was.

It imports only the robot's config and :mod:`ec2c_gym.datasets.batched_save` of the package
(LeRobot and pyarrow only when used).
"""

from __future__ import annotations

import copy
import json
import shutil
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ec2c_gym.datasets.batched_save import batched_embedding
from ec2c_gym.robot.config import CONTROL_DT_S, camera_feature

#: The control rate, and so the dataset's frame rate (60).
FPS = round(1.0 / CONTROL_DT_S)
#: The cameras' video codec: H.264 (libx264) wrote a 600-frame 96 x 96 episode in 1.3 s here
#: against 1.6 s for LeRobot's default AV1 (libsvtav1), both through LeRobot's encoder
#: (docs/datasets.md, ``benchmarks/bench_record_cameras.py``).
VCODEC = "h264"
#: Per-episode metadata file, in the dataset's ``meta`` folder.
EPISODES_SIDECAR = "meta/ec2c_episodes.jsonl"

#: Pose component names of one arm.
POSE_NAMES = ("x", "y", "z", "roll", "pitch", "yaw", "gripper_width")
#: Dataset feature -> column of :func:`ec2c_gym.datasets.simulate.simulate_episode`'s frames.
FRAME_COLUMNS = {
    "observation.execution": "execution",
    "observation.command": "command",
    "observation.state": "state",
    "observation.mismatch": "mismatch",
    "observation.environment_state": "environment_state",
    "action": "action",
}


class RecordError(ValueError):
    """A bad recording request or an unusable output folder (its message is one line)."""


def fail(message: str) -> RecordError:
    return RecordError(message.replace("\n", " "))


def remove(path: Path) -> None:
    """Delete the file or folder ``path`` if it exists."""
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


def sidecar_of(root: Path) -> Path:
    """The episode metadata file of the part at ``root``."""
    return root.with_name(root.name + ".jsonl")


def load_episode_metadata(root: str | Path) -> list[dict[str, Any]]:
    """The per-episode metadata (``meta/ec2c_episodes.jsonl``) of a recorded dataset."""
    path = Path(root) / EPISODES_SIDECAR
    return [json.loads(line) for line in path.read_text().splitlines()]


def dataset_features(env: Any) -> dict[str, dict[str, Any]]:
    """The LeRobot feature spec of a recording of ``env``."""
    u = env.unwrapped
    prefixes = [p.rstrip("/_") for p in u.task.arm_prefixes]
    pose = [f"{p}_{n}" if p else n for p in prefixes for n in POSE_NAMES]
    n = len(pose)

    def vec(names: list[str]) -> dict[str, Any]:
        return {"dtype": "float32", "shape": (len(names),), "names": names}

    features = {
        "observation.execution": vec(pose),
        "observation.command": vec(pose),
        "observation.state": vec([f"E_{p}" for p in pose] + [f"C_{p}" for p in pose]),
        "observation.mismatch": vec([f"mismatch_{p}" for p in pose]),
        "observation.environment_state": vec(
            [f"task_state_{i}" for i in range(u.task.task_state_dim)]
        ),
        "action": vec(pose),
    }
    assert len(features["observation.state"]["names"]) == 2 * n
    h, w = u.obs_config.image_size
    for cam in u.obs_config.cameras:
        features[camera_feature(cam)] = {
            "dtype": "video",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        }
    return features


class PartWriter:
    """One checkpoint part: a LeRobot dataset of the episodes :meth:`add` is given."""

    def __init__(self, root: Path, spec: dict[str, Any]) -> None:
        self.root = root
        # LeRobot writes each video's encoding into its feature's dict ("info"): a copy, so that
        # the spec stays the one every later part and check of this process reads.
        features = copy.deepcopy(spec["features"])
        self.ds = spec["lerobot"].create(
            repo_id=f"{spec['repo_id']}-{root.name}",
            fps=FPS,
            features=features,
            root=root,
            robot_type=spec["robot_type"],
            use_videos=any(f["dtype"] == "video" for f in features.values()),
            video_backend="pyav",
            vcodec=spec["vcodec"],
        )
        self.task = spec["task"]
        self.meta: list[dict[str, Any]] = []

    def add(self, seed: int, episode: dict[str, Any]) -> None:
        frames = episode["frames"]
        video_keys = [k for k in frames if k.startswith("images.")]  # images.<camera>
        for t in range(len(frames["action"])):
            frame: dict[str, Any] = {
                key: frames[src][t].astype(np.float32) for key, src in FRAME_COLUMNS.items()
            }
            for k in video_keys:
                frame[camera_feature(k.removeprefix("images."))] = frames[k][t]
            frame["task"] = self.task
            self.ds.add_frame(frame)
        with batched_embedding():
            self.ds.save_episode()
        self.meta.append({**episode["meta"], "task": self.task})

    def finalize(self) -> None:
        """Finish the LeRobot dataset and write the sidecar (:func:`sidecar_of`)."""
        self.ds.finalize()
        sidecar_of(self.root).write_text("".join(json.dumps(m) + "\n" for m in self.meta))


# ---------------------------------------------------------------------- the keep-write loop
@dataclass
class Kept:
    """What a run of the loop did: the kept seeds in order, the episodes tried and successful,
    the seconds spent writing; ``exhausted`` if it stopped at its try limit."""

    seeds: list[int] = field(default_factory=list)
    tried: int = 0
    successes: int = 0
    write_seconds: float = 0.0
    seconds: float = 0.0
    exhausted: bool = False


def write_kept(
    episodes: Iterable[tuple[int, dict[str, Any]]],
    *,
    keep_failures: bool,
    new_part: Callable[[], PartWriter],
    close_part: Callable[[PartWriter, int], None],
    wanted: int | None = None,
    part_size: int | None = None,
    max_tries: int | None = None,
    bar: Any = None,
) -> Kept:
    """Keep the successful (with ``keep_failures`` all) of ``episodes`` ((seed, episode) in seed
    order) and write them into parts: ``new_part()`` opens one, ``close_part(part, next_seed)``
    finishes it once it holds ``part_size``, once ``wanted`` episodes are kept (the loop then
    stops, asking for no further episode) or at the end of ``episodes``. After ``max_tries``
    episodes it stops with ``exhausted`` set, leaving the open part unfinished."""
    kept = Kept()
    if wanted is not None and wanted <= 0:
        return kept

    def close(part: PartWriter, next_seed: int) -> None:
        t = time.perf_counter()
        close_part(part, next_seed)
        kept.write_seconds += time.perf_counter() - t

    part: PartWriter | None = None
    seed = 0
    for seed, episode in episodes:
        kept.tried += 1
        ok = episode["meta"]["success"]
        kept.successes += ok
        if ok or keep_failures:
            t = time.perf_counter()
            if part is None:
                part = new_part()
            part.add(seed, episode)
            kept.write_seconds += time.perf_counter() - t
            kept.seeds.append(seed)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.set_postfix_str(f"success {kept.successes}/{kept.tried}", refresh=False)
        finished = wanted is not None and len(kept.seeds) >= wanted
        if part is not None and (finished or (part_size and len(part.meta) >= part_size)):
            close(part, seed + 1)
            part = None
        if finished:
            return kept
        if max_tries is not None and kept.tried >= max_tries:
            kept.exhausted = True
            return kept
    if part is not None:
        close(part, seed + 1)
    return kept


def progress_bar(env_id: str, episodes: int, done: int) -> Any:
    """The recording's progress bar (kept episodes, on stderr)."""
    return tqdm(total=episodes, initial=done, unit="ep", desc=env_id, file=sys.stderr)


def gave_up(done: int, episodes: int, tried: int, successes: int) -> RecordError:
    """The error of a recording that reached its try limit before ``episodes``."""
    return fail(
        f"only {done} of {episodes} episodes after {tried} tries "
        f"({successes} successful); use --keep-failures or fewer episodes"
    )


# ---------------------------------------------------------------------- can it be extended
def check_first_part(root: Path, spec: dict[str, Any], episodes: int, env_id: str) -> None:
    """Refuse (:class:`RecordError`) unless the finished recording at ``root`` (``episodes``
    of ``env_id``) can be the first part of a longer one whose parts :class:`PartWriter`
    writes with ``spec``: everything merging them needs, checked by reading only."""
    problem = _sidecar_problem(root, episodes, env_id)
    if problem is None:
        info = _read_info(root)
        if isinstance(info, str):
            problem = info
        else:
            problem = _info_problem(info, spec, episodes) or _files_problem(root, info, episodes)
    if problem is not None:
        raise fail(f"cannot extend {root}: {problem}; nothing was changed")


def _sidecar_problem(root: Path, episodes: int, env_id: str) -> str | None:
    if not (root / EPISODES_SIDECAR).is_file():
        return f"its episode metadata {EPISODES_SIDECAR} is missing"
    try:
        meta = load_episode_metadata(root)
        indices = [m["episode_index"] for m in meta]
        envs = {m.get("env_id") for m in meta}
    except OSError as exc:
        return f"cannot read {EPISODES_SIDECAR}: {exc.strerror or exc}"
    except (ValueError, KeyError, TypeError, AttributeError):
        return f"{EPISODES_SIDECAR} is corrupt"
    if len(meta) != episodes:
        return f"{EPISODES_SIDECAR} lists {len(meta)} episodes, the recording {episodes}"
    if indices != list(range(episodes)):
        return f"{EPISODES_SIDECAR} is not in episode order"
    if envs != {env_id}:
        return f"{EPISODES_SIDECAR} holds episodes of {sorted(map(str, envs - {env_id}))}"
    return None


def _read_info(root: Path) -> dict[str, Any] | str:
    """LeRobot's ``meta/info.json``, or what is wrong with it."""
    try:
        info = json.loads((root / "meta" / "info.json").read_text())
        if all(isinstance(v, dict) for v in info["features"].values()):
            return info
    except FileNotFoundError:
        return "meta/info.json is missing"
    except OSError as exc:
        return f"cannot read meta/info.json: {exc.strerror or exc}"
    except (ValueError, KeyError, TypeError, AttributeError):
        pass
    return "meta/info.json is corrupt"


def _info_problem(info: dict[str, Any], spec: dict[str, Any], episodes: int) -> str | None:
    from lerobot.datasets.lerobot_dataset import CODEBASE_VERSION
    from lerobot.datasets.utils import DEFAULT_FEATURES

    if info.get("codebase_version") != CODEBASE_VERSION:
        return f"it is a LeRobot {info.get('codebase_version')} dataset, not {CODEBASE_VERSION}"
    if info.get("fps") != FPS:
        return f"it is recorded at {info.get('fps')} fps, not {FPS}"
    if info.get("robot_type") != spec["robot_type"]:
        return f"its robot type is {info.get('robot_type')}, not {spec['robot_type']}"
    if info.get("total_episodes") != episodes:
        return f"meta/info.json counts {info.get('total_episodes')} episodes, not {episodes}"
    features = info["features"]
    found = {k: {a: b for a, b in v.items() if a != "info"} for k, v in features.items()}
    expected = {
        k: {a: b for a, b in v.items() if a != "info"}
        for k, v in json.loads(json.dumps({**spec["features"], **DEFAULT_FEATURES})).items()
    }
    differ = sorted(k for k in expected.keys() | found.keys() if expected.get(k) != found.get(k))
    if differ:
        return f"its features differ from this recording's ({', '.join(differ)})"
    codec = _codec_name(spec["vcodec"])
    codecs = {(v.get("info") or {}).get("video.codec") for v in features.values()}
    other = sorted(map(str, codecs - {None, codec})) if codec is not None else []
    if other:
        return f"its videos are {other[0]}, this recording writes {codec} ({spec['vcodec']})"
    return None


def _codec_name(vcodec: str) -> str | None:
    """The codec LeRobot's ``vcodec`` encoder writes, as a video's info names it."""
    try:
        import av

        return av.Codec(vcodec, "w").canonical_name
    except Exception:  # an encoder PyAV does not know: LeRobot says so when it writes
        return None


def _files_problem(root: Path, info: dict[str, Any], episodes: int) -> str | None:
    """The tasks, the episode table and the data and video files it points to."""
    import pyarrow.parquet as pq

    if not (root / "meta" / "tasks.parquet").is_file():
        return "meta/tasks.parquet is missing"
    videos = [k for k, v in info["features"].items() if v.get("dtype") == "video"]
    columns = ["data/chunk_index", "data/file_index"]
    columns += [f"videos/{k}/{i}" for k in videos for i in ("chunk_index", "file_index")]
    tables = sorted((root / "meta" / "episodes").rglob("*.parquet"))
    try:
        rows = [row for f in tables for row in pq.read_table(f, columns=columns).to_pylist()]
        needed = {
            info["data_path"].format(chunk_index=r[columns[0]], file_index=r[columns[1]])
            for r in rows
        }
        needed |= {
            info["video_path"].format(
                video_key=k,
                chunk_index=r[f"videos/{k}/chunk_index"],
                file_index=r[f"videos/{k}/file_index"],
            )
            for k in videos
            for r in rows
        }
    except (OSError, ValueError, KeyError, TypeError, AttributeError, IndexError):
        return "its episode table meta/episodes/ is unreadable"
    if len(rows) != episodes:
        return f"its episode table meta/episodes/ lists {len(rows)} episodes, not {episodes}"
    missing = sorted(p for p in needed if not (root / p).is_file())
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        return f"{missing[0]} is missing{more}"
    return None


__all__ = [
    "EPISODES_SIDECAR",
    "FPS",
    "FRAME_COLUMNS",
    "POSE_NAMES",
    "Kept",
    "PartWriter",
    "RecordError",
    "check_first_part",
    "dataset_features",
    "fail",
    "gave_up",
    "load_episode_metadata",
    "progress_bar",
    "remove",
    "sidecar_of",
    "write_kept",
]
