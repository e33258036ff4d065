"""One DAgger episode: a learned chunk policy and the observation-only expert, mixed by chunk.

:func:`dagger_setup` makes the env (``obs_mode="EC"`` at the checkpoint's history and stride)
and the :class:`~ec2c_gym.chunking.runner.ChunkRunner` of the checkpoint's protocol, driving a
:class:`MixedPolicy`: at every inference the learner (its I/O's part of the observation,
:func:`learner_view`) and the expert (the ceilings' observed chunked planner,
:func:`~ec2c_gym.chunking.planner.observation_only_expert`, from the latest tick,
:func:`expert_view`) plan a chunk from the same tick, and the expert's runs with probability
``beta`` (coins seeded by the episode's seed). :func:`dagger_episode` returns the frames and
sidecar line the recorder writes; the ``action`` of tick t is the expert's chunk of the last
inference begun by t on the chunk's own time line, as a demonstration's frames hold the
operator's commands (:func:`expert_labels`), and the sidecar the mean learner-expert TCP
distance over the rows that run (:func:`agreement_mm`).
"""

from __future__ import annotations

import math
from collections.abc import Generator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np

from ec2c_gym import _core
from ec2c_gym.chunking.planner import observation_only_expert
from ec2c_gym.chunking.runner import ChunkRunner
from ec2c_gym.cluster import one_thread
from ec2c_gym.datasets.parts import FRAME_COLUMNS
from ec2c_gym.operators.lookup import make_operator
from ec2c_gym.policies.checkpoint import CheckpointPolicy

#: The column of the observation that holds each one-column I/O's state.
_ONE_COLUMN = {"E": ("execution", "command"), "C": ("command", "execution")}


def learner_view(obs: dict[str, Any], obs_mode: str) -> dict[str, Any]:
    """What an env made with ``obs_mode`` observes, from an ``"EC"`` observation of the same
    history: for ``"E"`` (``"C"``) the state is the execution (command) window flattened."""
    if obs_mode == "EC":
        return obs
    keep, drop = _ONE_COLUMN[obs_mode]
    view = {k: v for k, v in obs.items() if k != drop}
    view["state"] = np.asarray(obs[keep]).reshape(-1)
    return view


def expert_view(obs: dict[str, Any]) -> dict[str, Any]:
    """The latest tick of an ``"EC"`` observation: E, C, their state row and the task state."""
    rows = len(obs["execution"])
    return {
        "execution": obs["execution"][-1:],
        "command": obs["command"][-1:],
        "state": np.asarray(obs["state"]).reshape(rows, -1)[-1],
        "task_state": obs["task_state"],
    }


@dataclass
class Inference:
    """One inference of an episode: its tick, whose chunk ran and both chunks."""

    tick: int
    #: The command sent before it (the executor's, the chunk's interpolation starts there).
    start: np.ndarray
    expert_ran: bool
    delivered: np.ndarray
    expert: np.ndarray
    learner: np.ndarray


class MixedPolicy:
    """The runner's chunk policy: the learner's or the expert's chunk, by a coin per chunk."""

    def __init__(self, learner: Any, expert: Any, beta: float, obs_mode: str) -> None:
        self.learner, self.expert, self.beta, self.obs_mode = learner, expert, beta, obs_mode
        self.uses_prefix = bool(getattr(learner, "uses_prefix", False))
        self.executor: Any = None
        self.log: list[Inference] = []
        self.seed_coins(0)

    def reset(self, env: Any, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self.learner.reset(env, learner_view(obs, self.obs_mode), info)
        self.expert.reset(env, expert_view(obs), info)
        self.log = []

    def seed_coins(self, seed: int) -> None:
        """The coins of the next episode, drawn from its seed."""
        self.rng = np.random.default_rng(int(seed))

    def __call__(self, obs: dict[str, Any], prefix: Any = None, mask: Any = None) -> np.ndarray:
        kw = {} if prefix is None else {"prefix": prefix, "mask": mask}
        mine = np.asarray(self.learner(learner_view(obs, self.obs_mode), **kw), np.float64)
        theirs = np.asarray(self.expert(expert_view(obs), **kw), np.float64)
        expert_ran = bool(self.rng.random() < self.beta)
        chunk = theirs if expert_ran else mine
        ex = self.executor
        self.log.append(Inference(ex.now, ex.last_command, expert_ran, chunk, theirs, mine))
        return chunk


def expert_labels(ex: _core.ChunkExecutor, log: list[Inference], ticks: int) -> np.ndarray:
    """The label of every tick: the expert's chunk of the last inference begun by then, on
    that chunk's own time line (a replica of ``ex`` without latency, from the command sent
    before the inference: row j at the inference's tick + (j+1) k - 1, interpolated as ``ex``
    interpolates, its last row held once it runs out)."""
    labels = np.empty((ticks, ex.dim))
    ends = [inf.tick for inf in log[1:]] + [ticks]
    for inf, end in zip(log, ends, strict=True):
        replica = _core.ChunkExecutor(
            ex.dim, horizon=ex.horizon, exec_horizon=ex.horizon, interp=ex.interp,
            mode="naive_async",
        )  # fmt: skip
        replica.reset(inf.start)
        replica.begin_inference(0)
        replica.deliver_chunk(inf.expert)
        for t in range(inf.tick, min(end, ticks)):
            labels[t] = labels[t - 1] if replica.needs_inference() else replica.tick()
    return labels


def train_frames(log: list[Inference], ticks: int) -> list[int]:
    """The frames a training window may start at: every frame of a chunk the expert ran (the
    state follows the plan its labels come from, as in a demonstration), and of a chunk the
    learner ran its inference tick alone (later, the state follows the learner's chunk, not the
    plan the labels were taken from)."""
    ends = [inf.tick for inf in log[1:]] + [ticks]
    frames: list[int] = []
    for inf, end in zip(log, ends, strict=True):
        if inf.expert_ran:
            frames.extend(range(inf.tick, min(end, ticks)))
        elif inf.tick < ticks:
            frames.append(inf.tick)
    return frames


def agreement_mm(log: list[Inference], latencies: list[int], ex: _core.ChunkExecutor) -> float:
    """The mean over inferences of the learner-expert TCP distance (mm) on the rows that run."""
    dists = []
    for inf, d in zip(log, latencies, strict=True):
        first = 0 if ex.mode == "sync" else math.ceil(d / ex.interp)
        rows = slice(first, max(first + 1, ex.exec_horizon))
        a = inf.learner[rows].reshape(-1, ex.dim // 7, 7)[..., :3]
        b = inf.expert[rows].reshape(-1, ex.dim // 7, 7)[..., :3]
        dists.append(1000.0 * float(np.linalg.norm(a - b, axis=-1).mean()))
    return float(np.mean(dists)) if dists else math.nan


@dataclass
class DaggerSetup:
    """An env, its runner and the runner's :class:`MixedPolicy`, for consecutive episodes."""

    env: gym.Env
    runner: ChunkRunner
    policy: MixedPolicy
    context: dict[str, Any]


def dagger_setup(learner: Any, setting: dict[str, Any]) -> DaggerSetup:
    """The env and runner of ``learner`` (a :class:`~ec2c_gym.policies.checkpoint.CheckpointPolicy`)
    for ``setting``: ``env_id``, ``mode``, ``latency``, ``beta`` and what the sidecar names
    (``round``, ``policy``)."""
    spec = learner.spec
    env = spec.wrap(gym.make(setting["env_id"], **{**spec.env_kwargs(), "obs_mode": "EC"}))
    expert = observation_only_expert(setting["env_id"], spec.t_pred, spec.step, setting["mode"])
    mixed = MixedPolicy(learner, expert, setting["beta"], spec.obs_mode)
    runner = ChunkRunner(
        env,
        mixed,
        mode=setting["mode"],
        horizon=spec.t_pred,
        interp=spec.step,
        latency=setting["latency"],
    )
    expert.exec_horizon = runner.executor.exec_horizon
    mixed.executor = runner.executor
    return DaggerSetup(env, runner, mixed, setting)


def dagger_episode(setup: DaggerSetup, seed: int) -> dict[str, Any]:
    """One episode of ``seed``: ``{"frames", "meta"}`` as the recorder's parts take them."""
    u = cast(Any, setup.env.unwrapped)
    setup.policy.seed_coins(seed)
    cameras = tuple(u.obs_config.cameras)
    cols: dict[str, list[Any]] = {k: [] for k in FRAME_COLUMNS.values() if k != "action"}
    images: dict[str, list[np.ndarray]] = {c: [] for c in cameras}

    def on_step(obs: Any, info: Any, action: Any, next_obs: Any, next_info: Any) -> None:
        cols["execution"].append(info["execution"])
        cols["command"].append(info["command"])
        cols["mismatch"].append(info["mismatch"])
        cols["state"].append(expert_view(obs)["state"])
        cols["environment_state"].append(obs["task_state"])
        for c in cameras:
            images[c].append(obs["images"][c])

    report = setup.runner.run_episode(int(seed), on_step=on_step)
    ex, log = setup.runner.executor, setup.policy.log
    frames = {k: np.asarray(v, dtype=np.float64) for k, v in cols.items()}
    ticks = len(frames["execution"])
    frames["action"] = expert_labels(ex, log, ticks)
    for c in cameras:
        frames[f"images.{c}"] = np.asarray(images[c], dtype=np.uint8)
    meta = _meta(u, setup, report, seed)
    meta["dagger"]["agreement_mm"] = agreement_mm(log, report.latency_ticks, ex)
    meta["dagger"]["chunks"] = len(log)
    meta["dagger"]["expert_chunks"] = sum(i.expert_ran for i in log)
    meta["dagger"]["train_frames"] = train_frames(log, ticks)
    if cameras:
        meta["camera_every"] = u.obs_config.camera_every
    return {"frames": frames, "meta": meta}


def local_episodes(
    checkpoint: Path, setting: dict[str, Any], seeds: list[int]
) -> Generator[tuple[int, dict[str, Any]], None, None]:
    """``(seed, episode)`` of ``seeds`` in order, the learner loaded from ``checkpoint``."""
    device = setting.get("device", "cpu")
    setup = dagger_setup(CheckpointPolicy(checkpoint, device=device), setting)
    try:
        for seed in seeds:
            yield seed, dagger_episode(setup, seed)
    finally:
        setup.env.close()


def dagger_block(checkpoint: str, setting: dict[str, Any], seeds: list[int]) -> list[Any]:
    """A Ray task: :func:`local_episodes` of ``seeds``, one thread."""
    one_thread()
    return list(local_episodes(Path(checkpoint), setting, seeds))


def _meta(u: Any, setup: DaggerSetup, report: Any, seed: int) -> dict[str, Any]:
    """The episode's sidecar line: the recorder's fields, and what DAgger adds."""
    c = setup.context
    expert = f"ObservationOnly({make_operator(c['env_id']).name}) planning on ObservedStart"
    return {
        "env_id": c["env_id"],
        "seed": int(seed),
        "success": bool(report.success),
        "stages": report.stages,
        "steps": report.steps,
        "physics_unstable": bool(report.unstable),
        "controller": asdict(u.episode_controller),
        "payload_mass": float(u.episode_controller.payload_mass),
        "object_masses": u.scene.task.episode_params(u.record),
        "hidden_params": u.scene.hidden.as_dict(u.episode_hidden),
        "operator": "dagger",
        "operator_settings": {},
        "operator_stats": {},
        "human_model": None,
        "dagger": {
            "round": c["round"],
            "beta": c["beta"],
            "policy": c["policy"],
            "expert": expert,
            "mode": c["mode"],
            "latency_s": c["latency"],
        },
    }


__all__ = [
    "DaggerSetup",
    "Inference",
    "MixedPolicy",
    "agreement_mm",
    "dagger_block",
    "dagger_episode",
    "dagger_setup",
    "expert_labels",
    "expert_view",
    "learner_view",
    "local_episodes",
    "train_frames",
]
