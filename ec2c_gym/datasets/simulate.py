"""The simulation side of recording: one episode per seed, with the task's operator.

Needs only ec2c-gym itself (no LeRobot): :func:`simulate_episode` returns the frames and the
episode's metadata as plain numpy arrays and dicts, which :mod:`ec2c_gym.datasets.parts`
writes through LeRobot's API. :class:`Simulator` runs it in this process or in worker
processes, in seed order (:mod:`ec2c_gym.datasets.record_ray` runs it on Ray);
:func:`simulate_vector` runs N episodes at once on the vector env, one operator per
environment, and gives the same episodes in the same order.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Generator
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from ec2c_gym.chunking.demonstrator import ExpertDemonstrator
from ec2c_gym.cluster import one_thread
from ec2c_gym.datasets.parts import FPS, FRAME_COLUMNS
from ec2c_gym.envs.episode import EpisodeOutcome, run_episode, run_rows
from ec2c_gym.envs.views import RowEpisode
from ec2c_gym.operators.base import ScriptedOperator
from ec2c_gym.operators.human import HumanOperator
from ec2c_gym.operators.lookup import make_operator

if TYPE_CHECKING:
    from ec2c_gym.envs.scene import Scene
    from ec2c_gym.envs.vector import EC2CVectorEnv

#: The cameras' rate in a recording, frames per second: the paper's cameras run at its 20 Hz
#: model rate, and a frame rendered at 60 Hz would repeat information the policy never reads.
CAMERA_FPS = 20


def make_env_and_operator(
    env_id: str,
    *,
    cameras: tuple[str, ...] = (),
    image_size: tuple[int, int] = (96, 96),
    camera_fps: int = CAMERA_FPS,
    human_model: bool = True,
    human_config: Any = None,
    env_kwargs: dict[str, Any] | None = None,
    num_envs: int = 1,
    expert: bool = False,
) -> tuple[Any, Any]:
    """The env (EC, T_obs = 1) and operator a recording uses; with ``num_envs`` > 1 the vector
    env and one operator per environment. The cameras render ``camera_fps`` times a second (a
    divisor of the control rate) and hold their frame in between. ``expert``: the operator is
    the observation-only expert (:class:`~ec2c_gym.chunking.demonstrator.ExpertDemonstrator`,
    one env: it plans on a fork of it; no human model)."""
    kwargs = dict(obs_mode="EC", obs_history=1, **(env_kwargs or {}))
    kwargs.update(cameras=tuple(cameras), image_size=tuple(image_size))
    if cameras:
        kwargs["camera_every"] = FPS // camera_fps
    env: Any
    if num_envs == 1:
        env = gym.make(env_id, **kwargs)
    else:
        env = gym.make_vec(
            env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
        )
    if expert:
        if num_envs != 1:
            raise ValueError("the expert plans on a fork of one env: num_envs must be 1")
        return env, ExpertDemonstrator(env_id)
    operators = [make_operator(env_id) for _ in range(num_envs)]
    if human_model:
        operators = [HumanOperator(op, human_config) for op in operators]
    return env, operators[0] if num_envs == 1 else operators


class _Frames:
    """One episode's frames, one row per step: the observation and info the command was sent
    from, and the command as sent (after the env's workspace clip: the next info's command)."""

    def __init__(self, cameras: tuple[str, ...]) -> None:
        self.cameras = cameras
        self.cols: dict[str, list[np.ndarray]] = {k: [] for k in FRAME_COLUMNS.values()}
        self.images: dict[str, list[np.ndarray]] = {c: [] for c in cameras}

    def add(self, obs: Any, info: Any, next_info: Any) -> None:
        cols = self.cols
        cols["execution"].append(info["execution"])
        cols["command"].append(info["command"])
        cols["mismatch"].append(info["mismatch"])
        cols["state"].append(obs["state"])
        cols["environment_state"].append(obs["task_state"])
        for c in self.cameras:
            self.images[c].append(obs["images"][c])
        cols["action"].append(next_info["command"])

    def arrays(self) -> dict[str, np.ndarray]:
        frames = {k: np.asarray(v, dtype=np.float64) for k, v in self.cols.items()}
        for c in self.cameras:
            frames[f"images.{c}"] = np.asarray(self.images[c], dtype=np.uint8)
        return frames


def _meta(
    env_id: str | None,
    scene: Scene,
    episode: RowEpisode,
    operator: ScriptedOperator,
    out: EpisodeOutcome,
) -> dict[str, Any]:
    """An episode's metadata; ``episode`` holds what it was reset with (``record``,
    ``controller``, ``hidden``)."""
    controller, record = episode.controller, episode.record
    assert controller is not None and record is not None, "an episode is recorded after its reset"
    return {
        "env_id": env_id,
        "seed": int(out.seed) if out.seed is not None else None,
        "success": out.success,
        "stages": out.stages,
        "steps": out.steps,
        "terminated": out.terminated,
        "truncated": out.truncated,
        "physics_unstable": out.unstable,
        "controller": asdict(controller),
        "payload_mass": float(controller.payload_mass),
        "object_masses": scene.task.episode_params(record),
        "hidden_params": scene.hidden.as_dict(episode.hidden),
        "operator": operator.name,
        "operator_settings": operator.settings(),
        "operator_stats": operator.episode_stats(),
        "human_model": operator.episode_params(),
    }


def simulate_episode(env: Any, operator: Any, seed: int, watch: Any = None) -> dict[str, Any]:
    """Run one episode and return its frames (arrays, one row per frame) and metadata.

    Frame t holds the observation before step t and the command sent at step t (after the
    env's clipping); the observation after the last step has no command and is not kept.
    ``watch`` (an ``on_step`` hook, a live viewer) sees every step after it is stored.
    """
    u = env.unwrapped
    frames = _Frames(tuple(u.obs_config.cameras))

    def on_step(obs: Any, info: Any, action: Any, next_obs: Any, next_info: Any) -> None:
        frames.add(obs, info, next_info)
        if watch is not None:
            watch(obs, info, action, next_obs, next_info)

    out = run_episode(env, operator, seed, on_step=on_step)
    episode = RowEpisode(
        record=u.record, controller=u.episode_controller, hidden=u.episode_hidden, seed=seed
    )
    env_id = u.spec.id if u.spec is not None else None
    meta = _meta(env_id, u.scene, episode, operator, out)
    if u.obs_config.cameras:
        meta["camera_every"] = u.obs_config.camera_every  # the frame cache's stride
    return {"frames": frames.arrays(), "meta": meta}


class _Row:
    """One environment of a vector recording: its operator and the episode in progress (a
    :class:`~ec2c_gym.envs.episode.RowDriver`)."""

    def __init__(
        self,
        venv: EC2CVectorEnv,
        i: int,
        operator: ScriptedOperator,
        seed: int,
        obs: dict[str, Any],
        info: dict[str, Any],
    ) -> None:
        self.venv, self.i, self.operator = venv, i, operator
        self.obs, self.info = venv.row_obs(obs, i), venv.row_info(info, i)
        operator.reset(venv.row_view(i), self.obs, self.info)
        self.cameras = tuple(venv.single_env.obs_config.cameras)
        self.frames = _Frames(self.cameras)
        self.outcome = EpisodeOutcome.start(seed, self.info)

    def act(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        return self.operator(self.obs, self.info)

    def step(self, obs: Any, info: Any, terminated: bool, truncated: bool) -> Any:
        """Log the step; the finished episode once it ended, else None."""
        venv, i = self.venv, self.i
        row_obs, row_info = venv.row_obs(obs, i), venv.row_info(info, i)
        self.frames.add(self.obs, self.info, row_info)
        self.outcome.tick(row_info)
        self.obs, self.info = row_obs, row_info
        if not (terminated or truncated):
            return None
        self.outcome.end(terminated, truncated, row_info)
        env_id = venv.spec.id if venv.spec is not None else None
        meta = _meta(env_id, venv.scene, venv.row_episode(i), self.operator, self.outcome)
        if self.cameras:
            meta["camera_every"] = venv.single_env.obs_config.camera_every
        return {"frames": self.frames.arrays(), "meta": meta}


def simulate_vector(
    venv: EC2CVectorEnv, operators: list[ScriptedOperator], first_seed: int
) -> Generator[tuple[int, dict[str, Any]], None, None]:
    """Episodes of seeds ``first_seed, first_seed + 1, ...`` on an EC2C vector env, in seed
    order: each environment runs one episode at a time with its own operator, and a finished
    one starts the next seed. Episode for episode what :func:`simulate_episode` gives."""

    def start(i: int, seed: int, obs: Any, info: Any) -> _Row:
        return _Row(venv, i, operators[i], seed, obs, info)

    ready: dict[int, Any] = {}
    wanted = first_seed
    for k, episode in run_rows(venv, itertools.count(first_seed), start):
        ready[first_seed + k] = episode
        while wanted in ready:
            yield wanted, ready.pop(wanted)
            wanted += 1


_WORKER: dict[str, Any] = {}


def _worker_init(spec: dict[str, Any]) -> None:

    one_thread()
    _WORKER["env"], _WORKER["operator"] = make_env_and_operator(**spec)


def _worker_run(seed: int) -> dict[str, Any]:
    return simulate_episode(_WORKER["env"], _WORKER["operator"], seed)


class Simulator:
    """Episodes of consecutive seeds, in seed order, from the main process (one env, or the
    vector env with ``num_envs`` > 1) or a worker pool."""

    def __init__(
        self, spec: dict[str, Any], workers: int, first_seed: int, num_envs: int = 1
    ) -> None:
        self.next_seed = first_seed
        self.workers = workers
        self.pool = None
        self.vector: Generator[tuple[int, dict[str, Any]], None, None] | None = None
        if num_envs > 1:
            self.env, operators = make_env_and_operator(**spec, num_envs=num_envs)
            self.vector = simulate_vector(self.env.unwrapped, operators, first_seed)
        elif workers > 1:
            import multiprocessing as mp

            # spawn: the main process holds torch / LeRobot threads, which fork would copy.
            self.pool = mp.get_context("spawn").Pool(workers, _worker_init, (spec,))
            self.pending: deque[tuple[int, Any]] = deque()
        else:
            self.env, self.operator = make_env_and_operator(**spec)

    def __iter__(self):
        if self.vector is not None:
            yield from self.vector
            return
        while True:
            if self.pool is None:
                seed = self.next_seed
                self.next_seed += 1
                yield seed, simulate_episode(self.env, self.operator, seed)
                continue
            while len(self.pending) < 2 * self.workers:
                self.pending.append(
                    (self.next_seed, self.pool.apply_async(_worker_run, (self.next_seed,)))
                )
                self.next_seed += 1
            seed, result = self.pending.popleft()
            yield seed, result.get()

    def close(self) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
            self.pool = None
        else:
            if self.vector is not None:
                self.vector.close()
            self.env.close()
