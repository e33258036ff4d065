"""Record an EC2C task's scripted-operator demonstrations into a LeRobot dataset (v3 format).

:func:`record` simulates seeds ``seed, seed + 1, ...`` of ``env_id`` with its scripted operator
(under the human model unless ``human_model=False``) and writes the first ``episodes`` successful
ones (every one with ``keep_failures``) to ``out`` through LeRobot's own API, whatever
``workers`` / ``num_envs`` / ``ray``, and returns a :class:`RecordSummary`. One frame per control
tick (60 fps): ``observation.execution``, ``observation.command``, ``observation.state``
(= [E, C]), ``observation.mismatch``, ``observation.environment_state``, optional
``observation.images.<camera>`` and ``action`` (the command sent, so ``action[t] ==
observation.command[t+1]``); per episode ``meta/ec2c_episodes.jsonl``. Checkpoint parts of
``part_size`` episodes are kept crash-safe by :mod:`ec2c_gym.datasets.store`: ``resume=True``
continues a killed run to the dataset an uninterrupted run makes. An existing ``out`` without
``resume``, a bad request or a refused resume raise :class:`RecordError` (one line) before
anything moves; disk and permission errors and a corrupt state raise it and leave ``out``
resumable. The keys' shapes, the episode metadata and the resume rules: ``docs/datasets.md``.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ec2c_gym.cluster import ClusterError, connect
from ec2c_gym.datasets.parts import (
    FPS,
    POSE_NAMES,
    VCODEC,
    Kept,
    PartWriter,
    RecordError,
    check_first_part,
    dataset_features,
    fail,
    gave_up,
    load_episode_metadata,
    progress_bar,
    write_kept,
)
from ec2c_gym.datasets.record_ray import record_parts_on_ray
from ec2c_gym.datasets.simulate import CAMERA_FPS, Simulator, make_env_and_operator
from ec2c_gym.datasets.store import Store
from ec2c_gym.envs.registry import REGISTRY, entry
from ec2c_gym.robot.checks import check_int

LEROBOT_HINT = 'recording needs LeRobot 0.4: pip install "ec2c-gym[lerobot]"'


@dataclass
class RecordSummary:
    """What a call to :func:`record` did.

    ``seconds`` is the simulate-and-write loop; ``write_seconds`` the part of it this process
    spent writing through LeRobot (0 on Ray, where the workers write), ``merge_seconds`` the
    final merge of the parts.
    """

    out: Path
    episodes: int
    new_episodes: int
    tried: int
    successes: int
    seconds: float
    seeds: list[int] = field(default_factory=list)
    write_seconds: float = 0.0
    merge_seconds: float = 0.0

    @property
    def episodes_per_minute(self) -> float:
        return 60.0 * self.new_episodes / self.seconds if self.seconds > 0 else math.nan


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


def record(
    env_id: str,
    episodes: int,
    out: str | Path,
    *,
    workers: int = 1,
    num_envs: int = 1,
    keep_failures: bool = False,
    cameras: tuple[str, ...] | list[str] = (),
    image_size: tuple[int, int] = (96, 96),
    camera_fps: int = CAMERA_FPS,
    seed: int = 0,
    human_model: bool = True,
    human_config: Any = None,
    env_kwargs: dict[str, Any] | None = None,
    resume: bool = False,
    part_size: int = 25,
    max_tries: int | None = None,
    vcodec: str = VCODEC,
    ray: str | None = None,
    progress: bool = True,
    expert: bool = False,
) -> RecordSummary:
    """Record ``episodes`` demonstrations of ``env_id`` into the LeRobot dataset at ``out``.

    Args:
        env_id: A registered id (``ec2c_gym.REGISTRY``).
        episodes: How many episodes the dataset holds in the end (>= 1).
        out: The dataset folder (the LeRobot ``root``); it must not exist unless ``resume``.
        workers: Simulation processes (1: simulate in this process).
        num_envs: Simulate this many episodes at once in this process, on the vector env
            (:class:`ec2c_gym.envs.vector.EC2CVectorEnv`, one operator per environment); the dataset
            is the one a single env records, episode for episode, its camera frames included.
            Not with ``workers`` > 1 or ``ray``.
        keep_failures: Keep failed episodes too (default: successful ones only).
        cameras: Cameras to record as videos (``"wrist"``, ``"head"``).
        image_size: (H, W) of the camera images.
        camera_fps: Frames rendered per second (a divisor of 60; default 20, the model rate);
            the dataset stays at 60 Hz and holds each frame until the next.
        seed: The first episode seed.
        human_model: Drive with :class:`ec2c_gym.operators.human.HumanOperator` over the task's
            scripted operator (False: the bare scripted operator).
        human_config: A :class:`ec2c_gym.operators.human.HumanModelConfig` (default parameters
            if None).
        env_kwargs: Further ``gym.make`` keyword arguments (controller settings, masses).
        resume: Continue the recording in ``out`` (it must have been made with the same
            settings); without it an existing ``out`` is refused.
        part_size: Episodes per checkpoint (what a killed run can lose at most).
        max_tries: Give up after this many simulated episodes in this run (a positive integer;
            default 20 x ``episodes``).
        vcodec: LeRobot's video codec (default :data:`~ec2c_gym.datasets.parts.VCODEC`).
        ray: Record on Ray (:mod:`ec2c_gym.cluster`): ``"local"`` for a local runtime, or a
            cluster's address; ``workers`` and ``part_size`` are then unused: each Ray task
            simulates a block of seeds and writes it as a part
            (:mod:`ec2c_gym.datasets.record_ray`), and the dataset is the one a local
            recording with the same settings writes, episode for episode.
        progress: Show a progress bar (on stderr).
        expert: Demonstrate with the observation-only expert (DAgger's and the observed
            chunked ceiling's planner, through the paper's chunking in sync at zero latency:
            :mod:`ec2c_gym.chunking.demonstrator`) instead of the scripted operator; no human
            model then (``human_model`` and ``human_config`` are unused), and not with
            ``num_envs`` > 1.

    Raises:
        RecordError: a bad request or a refused resume (one-line message); nothing is written
            or moved then.
    """
    check_arguments(env_id, episodes, workers, num_envs, part_size, seed, max_tries, cameras, ray)
    if expert and num_envs > 1:
        raise fail("the expert plans on a fork of one env: not with num_envs > 1")
    if expert:
        human_model, human_config = False, None
    ray_module = _connect(ray)
    out = Path(out)
    settings, spec = settings_and_spec(
        env_id,
        keep_failures,
        cameras,
        image_size,
        seed,
        human_model,
        human_config,
        env_kwargs,
        camera_fps,
        expert,
    )
    writer_spec = part_writer_spec(spec, vcodec)
    store = Store(out, settings, resume)
    try:
        store.check(episodes, lambda root, n: check_first_part(root, writer_spec, n, env_id))
        store.recover()
        if store.phase == "complete" and episodes <= store.done:
            return RecordSummary(out, store.done, 0, 0, 0, 0.0)
        if store.phase == "complete":
            store.extend()
        limit = max_tries if max_tries is not None else 20 * episodes
        if ray_module is not None:
            kept = record_parts_on_ray(
                ray_module, store, spec, writer_spec, episodes, keep_failures, limit, seed, progress
            )
        else:
            parallel = (workers, num_envs)
            kept = _record_parts(
                store,
                spec,
                writer_spec,
                episodes,
                parallel,
                keep_failures,
                part_size,
                limit,
                seed,
                progress,
            )
        summary = RecordSummary(
            out,
            store.done,
            len(kept.seeds),
            kept.tried,
            kept.successes,
            kept.seconds,
            seeds=kept.seeds,
            write_seconds=kept.write_seconds,
        )
        t = time.perf_counter()
        store.merge(writer_spec["repo_id"])
        summary.merge_seconds = time.perf_counter() - t
        return summary
    except OSError as exc:
        raise fail(f"cannot write {out}: {exc.strerror or exc}; it can be resumed") from None
    finally:
        store.close()


def check_arguments(
    env_id: str,
    episodes: Any,
    workers: Any,
    num_envs: Any,
    part_size: Any,
    seed: Any,
    max_tries: Any,
    cameras: Any,
    ray: str | None,
) -> None:
    """Refuse a bad request (:class:`RecordError`) before anything is touched."""
    if env_id not in REGISTRY:
        raise fail(f"unknown env {env_id!r}; known: {', '.join(REGISTRY)}")
    check_int("episodes", episodes, 1, error=RecordError)
    check_int("workers", workers, 1, error=RecordError)
    check_int("num_envs", num_envs, 1, error=RecordError)
    if num_envs > 1 and (workers > 1 or ray is not None):
        raise fail("num_envs > 1 records on one vector env: not with workers or ray")
    check_int("part_size", part_size, 1, error=RecordError)
    check_int("seed", seed, 0, error=RecordError)
    if max_tries is not None:
        check_int("max_tries", max_tries, 1, error=RecordError)


def settings_and_spec(
    env_id: str,
    keep_failures: bool,
    cameras: Any,
    image_size: Any,
    seed: int,
    human_model: bool,
    human_config: Any,
    env_kwargs: dict[str, Any] | None,
    camera_fps: Any = CAMERA_FPS,
    expert: bool = False,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The settings a resume must match (JSON) and the simulation spec of the workers; a
    camera rate that does not divide the control rate is refused (:class:`RecordError`)."""
    cameras = tuple(cameras)
    check_int("camera_fps", camera_fps, 1, error=RecordError)
    if FPS % camera_fps:
        raise fail(f"camera_fps must divide the control rate {FPS}, got {camera_fps}")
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
    if cameras:
        settings["camera_fps"] = int(camera_fps)
    if expert:  # only where used, so that an earlier recording resumes with equal settings
        settings["expert"] = True
    spec = {
        "env_id": env_id,
        "cameras": cameras,
        "image_size": tuple(image_size),
        "camera_fps": int(camera_fps),
        "human_model": human_model,
        "human_config": human_config,
        "env_kwargs": env_kwargs,
        "expert": bool(expert),
    }
    return settings, spec


def _connect(ray: str | None) -> Any:
    """The Ray module connected to ``ray`` (None: record locally)."""
    if ray is None:
        return None

    try:
        return connect(ray)
    except ClusterError as exc:
        raise fail(str(exc)) from None


#: The smallest frame side the AV1 encoder is given (measured here: 24 crashed, 28 worked).
AV1_MIN_PIXELS = 32


def part_writer_spec(spec: dict[str, Any], vcodec: str) -> dict[str, Any]:
    """What :class:`ec2c_gym.datasets.parts.PartWriter` needs, from a probe of the env and
    operator the recording makes (so neither can fail once a resume has moved anything)."""
    env_id = spec["env_id"]
    try:
        probe, _ = make_env_and_operator(**spec)
    except (TypeError, ValueError) as exc:
        raise fail(f"cannot make {env_id}: {exc}") from None
    features = dataset_features(probe)
    n_arms = probe.unwrapped.n_arms
    probe.close()
    lerobot = _import_lerobot()
    from lerobot.datasets.video_utils import resolve_vcodec

    try:
        resolve_vcodec(vcodec)  # the check LeRobot makes when it writes a part
    except ValueError as exc:
        raise fail(str(exc)) from None
    small = spec["cameras"] and min(spec["image_size"]) < AV1_MIN_PIXELS
    if vcodec == "libsvtav1" and small:
        # SVT-AV1 dies of a floating-point exception on tiny frames (24 x 24 here; 28 worked).
        raise fail(f"libsvtav1 needs frames of at least {AV1_MIN_PIXELS} pixels a side: use h264")
    return {
        "robot_type": "arx_r5" if n_arms == 1 else f"arx_r5_x{n_arms}",
        "vcodec": vcodec,
        "task": entry(env_id).task_text,
        "repo_id": f"ec2c/{env_id.removeprefix('EC2C-').lower()}",
        "features": features,
        "lerobot": lerobot,
    }


def _record_parts(
    store: Store,
    spec: dict[str, Any],
    writer_spec: dict[str, Any],
    episodes: int,
    parallel: tuple[int, int],
    keep_failures: bool,
    part_size: int,
    limit: int,
    first_seed: int,
    progress: bool,
) -> Kept:
    """Simulate episodes in seed order and write the kept ones into parts until ``episodes``."""
    done = store.done
    if done >= episodes:
        return Kept()
    start = time.perf_counter()
    bar = progress_bar(spec["env_id"], episodes, done) if progress else None

    workers, num_envs = parallel
    sim = Simulator(spec, workers, store.next_seed(first_seed), num_envs)
    try:
        kept = write_kept(
            sim,
            keep_failures=keep_failures,
            new_part=lambda: PartWriter(store.part_path(), writer_spec),
            close_part=store.finish_part,
            wanted=episodes - done,
            part_size=part_size,
            max_tries=limit,
            bar=bar,
        )
    finally:
        if bar is not None:
            bar.close()
        sim.close()
    if kept.exhausted:
        raise gave_up(done + len(kept.seeds), episodes, kept.tried, kept.successes)
    kept.seconds = time.perf_counter() - start
    return kept


__all__ = [
    "FPS",
    "POSE_NAMES",
    "RecordError",
    "RecordSummary",
    "dataset_features",
    "load_episode_metadata",
    "record",
]
