"""Record teleoperation demonstrations of an EC2C task into a LeRobot dataset (v3 format).

Everything on disk is written by LeRobot's own API: each checkpoint *part* is a
``LeRobotDataset.create(...)`` / ``add_frame`` / ``save_episode`` / ``finalize`` dataset, and the
finished dataset is the parts merged with LeRobot's ``aggregate_datasets``. Reload it with
``LeRobotDataset(repo_id, root=out, video_backend="pyav")``.

Per frame t (60 fps, one frame per control tick; the frame holds the observation o_t and the
command the operator sent after seeing it):

==================================  ===========  ===============================================
key                                 shape        content (float32)
==================================  ===========  ===============================================
``observation.execution``           (7 n_arms,)  measured pose E_t (``info["execution"]``)
``observation.command``             (7 n_arms,)  the last command sent C_t (``info["command"]``;
                                                 the reset pose at t = 0)
``observation.state``               (14 n_arms,) [E_t, C_t]
``observation.mismatch``            (7 n_arms,)  C_t minus E_t (``info["mismatch"]``)
``observation.environment_state``   (task,)      the task-state vector (noisy object poses)
``observation.images.<camera>``     (H, W, 3)    video (``--cameras``), uint8 RGB
``action``                          (7 n_arms,)  the command sent at t, after workspace clipping
                                                 (so ``action[t] == observation.command[t+1]``)
==================================  ===========  ===============================================

plus LeRobot's own ``timestamp``, ``frame_index``, ``episode_index``, ``index``, ``task_index``
and the task string. Per episode, LeRobot's episode table has no room for custom fields, so
``meta/ec2c_episodes.jsonl`` (one JSON object per episode, in episode order, with its
``episode_index``) holds the seed, success, the stage flags reached, steps, the controller
settings (gain scale, gravity-compensation scale, command delay, payload mass), the object
masses, the env keyword arguments, the operator and the operator model's parameters.

Episodes: seeds ``seed, seed + 1, ...`` are simulated in order; the dataset holds the first
``episodes`` successful ones (or the first ``episodes`` with ``keep_failures``), whatever the
number of workers, so a recording is reproducible. ``workers`` > 1 simulates (and renders) in
that many processes; one writer in the main process writes, in seed order.

Checkpoints and resume: episodes are written into parts of ``part_size`` episodes under
``<out>/.ec2c_record/parts/``; a part counts once LeRobot has finalized it and it is listed in
``<out>/.ec2c_record/state.json`` (written atomically). A killed run leaves at most one
unfinished part, which ``resume=True`` deletes before it continues from the first seed after the
last finished part; the result is the dataset an uninterrupted run would have made. An existing
``out`` is never overwritten: without ``resume`` it is refused.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ec2c_gym.datasets.simulate import _Simulator

#: The control rate, and so the dataset's frame rate.
FPS = 60
#: Folder (inside the output folder) that holds the recorder's own state and the parts.
STATE_DIR = ".ec2c_record"
#: Per-episode metadata file, in the dataset's ``meta`` folder.
EPISODES_SIDECAR = "meta/ec2c_episodes.jsonl"
LEROBOT_HINT = 'recording needs LeRobot 0.4: pip install "ec2c-gym[lerobot]"'

#: The task string of each id (LeRobot's per-frame language instruction).
TASKS: dict[str, str] = {
    "EC2C-PlugClear-v1": "Grasp the two-prong plug and insert it into the socket.",
    "EC2C-PlugBlind-v1": "Grasp the flanged plug and insert it into the socket.",
    "EC2C-ConveyorSort-v1": "Pick the box from the conveyor and drop it in the bin for its weight.",
    "EC2C-Wipe-v1": "Wipe the ink off the top of the microwave.",
    "EC2C-Toss-v1": "Grasp the cube and toss it into the bin.",
    "EC2C-Microwave-v1": "Press the button to open the microwave, put the object inside, close it.",
}

#: Pose component names of one arm.
POSE_NAMES = ("x", "y", "z", "roll", "pitch", "yaw", "gripper_width")


class RecordError(ValueError):
    """A bad recording request (its message is one line)."""


@dataclass
class RecordSummary:
    """What a call to :func:`record` did."""

    out: Path
    episodes: int
    new_episodes: int
    tried: int
    successes: int
    seconds: float
    seeds: list[int] = field(default_factory=list)

    @property
    def episodes_per_minute(self) -> float:
        return 60.0 * self.new_episodes / self.seconds if self.seconds > 0 else math.nan


# ---------------------------------------------------------------------- simulation (no LeRobot)
def _import_lerobot() -> Any:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    try:
        import datasets
        import torch
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as exc:
        raise RecordError(f"{LEROBOT_HINT} ({exc})") from None
    torch.set_num_threads(1)
    datasets.disable_progress_bars()
    return LeRobotDataset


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
        features[f"observation.images.{cam}"] = {
            "dtype": "video",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        }
    return features


_FRAME_KEYS = {
    "observation.execution": "execution",
    "observation.command": "command",
    "observation.state": "state",
    "observation.mismatch": "mismatch",
    "observation.environment_state": "environment_state",
    "action": "action",
}


def _write_json_atomic(path: Path, data: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


class _PartWriter:
    """One checkpoint part: a LeRobot dataset of up to ``part_size`` episodes."""

    def __init__(self, lerobot_cls: Any, root: Path, repo_id: str, features: dict, spec: dict):
        self.root = root
        self.ds = lerobot_cls.create(
            repo_id=repo_id,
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
        self.first_seed: int | None = None

    def add(self, seed: int, episode: dict[str, Any]) -> None:
        frames = episode["frames"]
        video_keys = [k for k in frames if k.startswith("images.")]
        for t in range(len(frames["action"])):
            frame: dict[str, Any] = {
                key: frames[src][t].astype(np.float32) for key, src in _FRAME_KEYS.items()
            }
            for k in video_keys:
                frame[f"observation.{k}"] = frames[k][t]
            frame["task"] = self.task
            self.ds.add_frame(frame)
        self.ds.save_episode()
        self.meta.append({**episode["meta"], "task": self.task})

    def finalize(self, sidecar: Path) -> None:
        self.ds.finalize()
        sidecar.write_text("".join(json.dumps(m) + "\n" for m in self.meta))


def _fail(message: str) -> RecordError:
    return RecordError(message.replace("\n", " "))


def record(
    env_id: str,
    episodes: int,
    out: str | Path,
    *,
    workers: int = 1,
    keep_failures: bool = False,
    cameras: tuple[str, ...] | list[str] = (),
    image_size: tuple[int, int] = (96, 96),
    seed: int = 0,
    human_model: bool = True,
    human_config: Any = None,
    env_kwargs: dict[str, Any] | None = None,
    resume: bool = False,
    part_size: int = 25,
    max_tries: int | None = None,
    vcodec: str = "libsvtav1",
    progress: bool = True,
) -> RecordSummary:
    """Record ``episodes`` demonstrations of ``env_id`` into the LeRobot dataset at ``out``.

    Args:
        env_id: A registered id (``ec2c_gym.ENV_SPECS``).
        episodes: How many episodes the dataset holds in the end (>= 1).
        out: The dataset folder (the LeRobot ``root``); it must not exist unless ``resume``.
        workers: Simulation processes (1: simulate in this process).
        keep_failures: Keep failed episodes too (default: successful ones only).
        cameras: Cameras to record as videos (``"wrist"``, ``"head"``).
        image_size: (H, W) of the camera images.
        seed: The first episode seed.
        human_model: Drive with :class:`ec2c_gym.teleop.human.HumanOperator` over the task's
            scripted operator (False: the bare scripted operator).
        human_config: A :class:`ec2c_gym.teleop.human.HumanModelConfig` (default parameters
            if None).
        env_kwargs: Further ``gym.make`` keyword arguments (controller settings, masses).
        resume: Continue the recording in ``out`` (it must have been made with the same
            settings); without it an existing ``out`` is refused.
        part_size: Episodes per checkpoint (what a killed run can lose at most).
        max_tries: Give up after this many simulated episodes (default 20 x ``episodes``).
        vcodec: LeRobot's video codec.
        progress: Show a progress bar (on stderr).

    Raises:
        RecordError: a bad request (one-line message); nothing is written then.
    """
    import gymnasium as gym

    import ec2c_gym

    # ---- validate everything before touching the disk
    if env_id not in ec2c_gym.ENV_SPECS:
        raise _fail(f"unknown env {env_id!r}; known: {', '.join(ec2c_gym.ENV_SPECS)}")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise _fail(f"episodes must be a positive integer, got {episodes!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise _fail(f"workers must be a positive integer, got {workers!r}")
    if isinstance(part_size, bool) or not isinstance(part_size, int) or part_size < 1:
        raise _fail(f"part_size must be a positive integer, got {part_size!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _fail(f"seed must be a non-negative integer, got {seed!r}")
    out = Path(out)
    cameras = tuple(cameras)
    settings = {
        "env_id": env_id,
        "keep_failures": bool(keep_failures),
        "cameras": list(cameras),
        "image_size": [int(v) for v in image_size],
        "seed": int(seed),
        "human_model": bool(human_model),
        "human_config": asdict(human_config) if human_config is not None else None,
        "env_kwargs": env_kwargs or {},
    }
    state_path = out / STATE_DIR / "state.json"
    if out.exists() and not resume:
        raise _fail(f"{out} already exists; pass --resume to continue that recording")
    if resume and out.exists():
        if not state_path.exists():
            raise _fail(f"{out} exists but is not an ec2c-gym recording (no {STATE_DIR}/)")
        state = json.loads(state_path.read_text())
        if state["settings"] != json.loads(json.dumps(settings)):
            diff = sorted(k for k in settings if state["settings"].get(k) != settings[k])
            raise _fail(
                f"{out} was recorded with other settings ({', '.join(diff)}); cannot resume"
            )
    else:
        state = None
    try:
        probe = gym.make(
            env_id, cameras=cameras, image_size=tuple(image_size), **(env_kwargs or {})
        )
    except (TypeError, ValueError) as exc:
        raise _fail(f"cannot make {env_id}: {exc}") from None
    features = dataset_features(probe)
    n_arms = probe.unwrapped.n_arms
    probe.close()
    lerobot_cls = _import_lerobot()

    # ---- the recorder's state
    parts_dir = out / STATE_DIR / "parts"
    if state is None:
        parts_dir.mkdir(parents=True)
        state = {"settings": settings, "parts": [], "complete": False, "episodes": 0}
        _write_json_atomic(state_path, state)
    repo_id = f"ec2c/{env_id.removeprefix('EC2C-').lower()}"
    # Drop what a killed run left: unfinished parts (not listed in the state).
    listed = {p["name"] for p in state["parts"]}
    for path in parts_dir.iterdir():
        if path.name.removesuffix(".jsonl") not in listed:
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    if state["complete"]:
        if episodes <= state["episodes"]:
            return RecordSummary(out, state["episodes"], 0, 0, 0, 0.0)
        # Extend a finished dataset: it becomes the first part of the new one.
        base = parts_dir / "part-00000"
        base.mkdir()
        for sub in ("meta", "data", "videos"):
            if (out / sub).exists():
                os.replace(out / sub, base / sub)
        os.replace(base / EPISODES_SIDECAR, parts_dir / f"{base.name}.jsonl")
        state["parts"] = [
            {"name": base.name, "episodes": state["episodes"], "next_seed": state["next_seed"]}
        ]
        state["complete"] = False
        _write_json_atomic(state_path, state)
    else:
        # A half-merged dataset is derived from the parts: made again below.
        for sub in ("meta", "data", "videos", f"{STATE_DIR}/merged"):
            if (out / sub).exists():
                shutil.rmtree(out / sub)
    done = sum(p["episodes"] for p in state["parts"])
    if done > episodes:
        raise _fail(f"{out} already holds {done} episodes, more than the {episodes} requested")

    next_seed = state["parts"][-1]["next_seed"] if state["parts"] else seed
    spec = {
        "env_id": env_id,
        "cameras": cameras,
        "image_size": tuple(image_size),
        "human_model": human_model,
        "human_config": human_config,
        "env_kwargs": env_kwargs,
    }
    writer_spec = {
        "robot_type": "arx_r5" if n_arms == 1 else f"arx_r5_x{n_arms}",
        "vcodec": vcodec,
        "task": TASKS.get(env_id, env_id),
    }
    limit = max_tries if max_tries is not None else 20 * episodes
    tried = successes = new = 0
    seeds: list[int] = []
    start = time.perf_counter()
    bar = None
    if progress and done < episodes:
        from tqdm import tqdm

        bar = tqdm(total=episodes, initial=done, unit="ep", desc=env_id, file=sys.stderr)
    part: _PartWriter | None = None
    sim = _Simulator(spec, workers, next_seed) if done < episodes else None
    try:
        if sim is not None:
            for ep_seed, episode in sim:
                tried += 1
                ok = episode["meta"]["success"]
                successes += ok
                if ok or keep_failures:
                    if part is None:
                        name = f"part-{len(state['parts']):05d}"
                        part = _PartWriter(
                            lerobot_cls,
                            parts_dir / name,
                            f"{repo_id}-{name}",
                            features,
                            writer_spec,
                        )
                    part.add(ep_seed, episode)
                    done += 1
                    new += 1
                    seeds.append(ep_seed)
                    if bar is not None:
                        bar.update(1)
                if bar is not None:
                    bar.set_postfix_str(f"success {successes}/{tried}", refresh=False)
                finished = done >= episodes
                if part is not None and (len(part.meta) >= part_size or finished):
                    name = part.root.name
                    part.finalize(parts_dir / f"{name}.jsonl")
                    state["parts"].append(
                        {"name": name, "episodes": len(part.meta), "next_seed": ep_seed + 1}
                    )
                    _write_json_atomic(state_path, state)
                    part = None
                if finished:
                    break
                if tried >= limit:
                    raise _fail(
                        f"only {done} of {episodes} episodes after {tried} tries "
                        f"({successes} successful); use --keep-failures or fewer episodes"
                    )
    finally:
        if bar is not None:
            bar.close()
        if sim is not None:
            sim.close()
    _merge(out, parts_dir, state, repo_id)
    _write_json_atomic(state_path, state)
    return RecordSummary(out, done, new, tried, successes, time.perf_counter() - start, seeds=seeds)


def _merge(out: Path, parts_dir: Path, state: dict[str, Any], repo_id: str) -> None:
    """Merge the finished parts into ``out`` with LeRobot's aggregate_datasets."""
    from lerobot.datasets.aggregate import aggregate_datasets

    names = [p["name"] for p in state["parts"]]
    merged = out / STATE_DIR / "merged"
    aggregate_datasets(
        repo_ids=[f"{repo_id}-{n}" for n in names],
        aggr_repo_id=repo_id,
        roots=[parts_dir / n for n in names],
        aggr_root=merged,
    )
    lines: list[str] = []
    for n in names:
        for line in (parts_dir / f"{n}.jsonl").read_text().splitlines():
            meta = json.loads(line)
            meta.pop("episode_index", None)
            meta = {"episode_index": len(lines), **meta}
            lines.append(json.dumps(meta))
    (merged / EPISODES_SIDECAR).write_text("".join(line + "\n" for line in lines))
    for sub in ("meta", "data", "videos"):
        if (merged / sub).exists():
            os.replace(merged / sub, out / sub)
    state["episodes"] = len(lines)
    state["next_seed"] = state["parts"][-1]["next_seed"]
    state["complete"] = True
    state["parts"] = []
    _write_json_atomic(out / STATE_DIR / "state.json", state)
    shutil.rmtree(parts_dir)
    shutil.rmtree(merged)
    parts_dir.mkdir()


def load_episode_metadata(root: str | Path) -> list[dict[str, Any]]:
    """The per-episode metadata (``meta/ec2c_episodes.jsonl``) of a recorded dataset."""
    path = Path(root) / EPISODES_SIDECAR
    return [json.loads(line) for line in path.read_text().splitlines()]
