"""Evaluating a trained checkpoint: ``ec2c-gym eval``.

:func:`evaluate` runs ``episodes`` held-out episodes of a checkpoint and returns an
:class:`EvalSummary`. The checkpoint's :class:`~ec2c_gym.policies.spec.PolicySpec` decides the
env's observation, the chunk length and the interpolation, so a policy cannot run with settings
other than its own; episodes run through :class:`~ec2c_gym.chunking.runner.ChunkRunner` in
``mode`` with a simulated ``latency`` (s), from ``start_stage`` on if given
(:class:`~ec2c_gym.envs.wrappers.StageStart`). Seeds start at ``seed_start`` (default
:data:`EVAL_SEED_START`); an overlap with the policy's training seeds raises :class:`EvalError`,
as do bad arguments. The summary holds each stage's and the success count with its Wilson 95 %
interval (:func:`wilson`, :class:`Rate`), the mean and per-episode maximum jerk and the chunk
switches' jumps (:func:`ec2c_gym.chunking.runner.switch_jumps`), written to ``<out>/eval.json``
and ``<out>/eval.md``; ``ray`` runs blocks of :data:`RAY_BLOCK` seeds as Ray tasks, with the
same summary. The protocol: ``docs/policies.md``.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from ec2c_gym.chunking.report import EVAL_SEED_START, EpisodeReport, wilson
from ec2c_gym.chunking.runner import MODES, ChunkRunner
from ec2c_gym.chunking.vector_runner import VectorChunkRunner
from ec2c_gym.cluster import ClusterError, check, connect, in_blocks, one_thread
from ec2c_gym.envs.video import FrameRecorder, write_gif
from ec2c_gym.envs.viewer import check_display
from ec2c_gym.envs.wrappers import StageStart
from ec2c_gym.robot.checks import check_int, check_seconds
from ec2c_gym.torch_device import resolve_device

#: Episodes per Ray task.
RAY_BLOCK = 5


class EvalError(ValueError):
    """An evaluation cannot run: bad arguments or seeds that overlap the training seeds."""


@dataclass
class Rate:
    """A count out of ``n`` with its Wilson 95 % interval."""

    count: int
    n: int
    low: float
    high: float

    @classmethod
    def of(cls, flags: list[bool]) -> Rate:
        k, n = int(sum(flags)), len(flags)
        return cls(k, n, *wilson(k, n))

    def __str__(self) -> str:
        return f"{self.count}/{self.n} [{self.low:.2f}, {self.high:.2f}]"


@dataclass
class EvalSummary:
    """What :func:`evaluate` measured."""

    policy: str
    env_id: str
    mode: str
    latency_s: float
    start_stage: str | None
    seeds: list[int]
    success: Rate
    stages: dict[str, Rate]
    jerk: float
    jerk_max: float
    switch_jump_mm: float
    switch_jump_max_mm: float
    first_switch_jump_mm: float
    unstable: int
    reports: list[dict[str, Any]] = field(default_factory=list)

    def markdown(self) -> str:
        head = ["success", *self.stages]
        mode = self.mode + (f", from {self.start_stage}" if self.start_stage else "")
        rows = [
            f"| policy | env | mode | latency (s) | {' | '.join(head)} | jerk (m/s^3) | "
            "max jerk (m/s^3) | switch jump (mm) | max switch jump (mm) |",
            "|" + "---|" * (len(head) + 8),
            f"| {self.policy} | {self.env_id} | {mode} | {self.latency_s:g} | "
            + " | ".join(str(r) for r in [self.success, *self.stages.values()])
            + f" | {self.jerk:.1f} | {self.jerk_max:.1f} | {self.switch_jump_mm:.2f} | "
            f"{self.switch_jump_max_mm:.2f} |",
        ]
        return "\n".join(rows) + "\n"


def _nan_stat(fn: Any, values: list[float]) -> float:
    return float(fn(values)) if not all(math.isnan(v) for v in values) else math.nan


def _check_seeds(seeds: list[int], trained: tuple[int, ...]) -> None:
    overlap = sorted(set(seeds) & set(trained))
    if overlap:
        shown = ", ".join(map(str, overlap[:5])) + (" ..." if len(overlap) > 5 else "")
        raise EvalError(
            f"evaluation seeds overlap the {len(trained)} training seeds ({shown}): "
            f"start at a seed above {max(trained)}"
        )


def evaluate(
    policy: str | Path,
    *,
    env_id: str | None = None,
    episodes: int = 50,
    mode: str | None = None,
    latency: float = 0.1,
    seed_start: int = EVAL_SEED_START,
    start_stage: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    video: int = 0,
    out: str | Path | None = None,
    ray: str | None = None,
    progress: bool = True,
    device: str = "auto",
    render: bool = False,
    num_envs: int = 1,
) -> EvalSummary:
    """Runs ``episodes`` held-out episodes of the checkpoint ``policy``; see the module doc.

    Args:
        policy: a checkpoint folder (``<train out>/pretrained_model``, or the training run's
            folder itself).
        env_id: the env to run (default: the one the demonstrations were recorded on).
        episodes: episodes, seeds ``seed_start ..``.
        mode: the executor mode (``sync``, ``naive_async``, ``temporal_ensemble``, ``inpaint``;
            None: the checkpoint's own, ``inpaint`` when trained with the committed prefix, else
            ``sync``).
        latency: the simulated inference latency in seconds.
        start_stage: start every episode where the scripted operator begins this stage
            (:class:`~ec2c_gym.envs.wrappers.StageStart`); the summary then scores this stage
            and the later ones.
        env_kwargs: further ``gym.make`` keywords of the evaluation env (a payload, a belt
            speed: a shift from training); the observation keywords are the checkpoint's and
            cannot be given here.
        video: record the first ``video`` episodes as ``<out>/video_<seed>.gif`` (20 fps,
            240 x 320, the overview camera).
        out: folder for ``eval.json``, ``eval.md`` and the videos (none written without it).
        ray: run the episodes as Ray tasks of :data:`RAY_BLOCK` seeds (``"local"``: a local
            runtime, or a cluster's address; :mod:`ec2c_gym.cluster`); every worker reads the
            checkpoint from ``policy``, so on a cluster it must be on shared storage. The
            summary equals a local run's: every episode depends on its seed alone.
        device: where the policy runs, one of :data:`~ec2c_gym.torch_device.TORCH_DEVICES`
            (``auto``: CUDA where there is a GPU); the Ray workers use it too.
        render: watch the episodes live in MuJoCo's viewer (``render_mode="human"``, real
            time; needs a display), not with ``ray`` or ``video``.
        num_envs: episodes simulated at once on the vector env, one batched policy call a
            tick for the rows that need an inference (:mod:`ec2c_gym.chunking.vector_runner`;
            from the first tick: no ``start_stage``, ``video``, ``render`` or memory; camera
            policies too, each row rendered as its single env renders).

    Raises:
        EvalError: bad arguments, or evaluation seeds among the training seeds.
    """
    from ec2c_gym.policies.checkpoint import CheckpointPolicy

    if mode is not None and mode not in MODES:
        raise EvalError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    check_int("episodes", episodes, 1, error=EvalError)
    check_seconds("latency", latency, EvalError)
    check_int("video", video, 0, error=EvalError)
    if video and out is None:
        raise EvalError("video needs an output folder (out)")
    check_int("num_envs", num_envs, 1, 256, error=EvalError)
    if num_envs > 1 and (start_stage is not None or video or render or ray is not None):
        raise EvalError(
            "num_envs > 1 runs from the first tick, here: not with start_stage, "
            "video, render or ray"
        )
    if render:
        if ray is not None or video:
            raise EvalError("render watches the episodes here, one window: not with ray or video")
        try:
            check_display()
        except ValueError as exc:
            raise EvalError(str(exc)) from None
    try:
        device = resolve_device(device)
    except ValueError as exc:
        raise EvalError(str(exc)) from None
    if ray is not None:
        try:
            check(ray)
        except ClusterError as exc:
            raise EvalError(str(exc)) from None
    policy = Path(policy)
    if (policy / "pretrained_model").is_dir():  # a training run's folder
        policy = policy / "pretrained_model"
    try:
        chunk_policy = CheckpointPolicy(policy, device=device)
    except ValueError as exc:
        raise EvalError(str(exc)) from None
    spec = chunk_policy.spec
    mode = mode or spec.default_mode
    if num_envs > 1 and (spec.memory or spec.kept):
        raise EvalError("num_envs > 1: the vector env gives no memory (a single env's wrapper)")
    seeds = list(range(seed_start, seed_start + episodes))
    _check_seeds(seeds, spec.train_seeds)
    env_id = env_id or spec.env_id
    kwargs = _env_kwargs(spec, env_kwargs)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
    setting = (env_id, kwargs, start_stage, mode, latency)
    if ray is not None:
        if video:
            raise EvalError("videos are written locally: evaluate without --ray to record them")
        _make_env(env_id, kwargs, start_stage, 0).close()  # bad keywords fail here, not remotely
        reports = _on_ray(ray, policy, setting, device, seeds, progress)
    elif num_envs > 1:
        reports = _on_vector(chunk_policy, setting, num_envs, seeds, progress)
    else:
        env, runner = _runner(chunk_policy, *setting, video, render)
        reports = _run(runner, env, seeds, video, out, f"eval {policy.parent.name}", progress)
        env.close()
    summary = _summarise(str(policy), setting, seeds, reports)
    if out is not None:
        (out / "eval.json").write_text(json.dumps(asdict(summary), indent=1))
        (out / "eval.md").write_text(summary.markdown())
    return summary


def _on_vector(
    chunk_policy: Any, setting: tuple, num_envs: int, seeds: list[int], progress: bool
) -> list[Any]:
    """The episodes of ``seeds`` on the vector env, ``num_envs`` at a time, in seed order."""
    env_id, kwargs, _, mode, latency = setting
    spec = chunk_policy.spec
    try:
        venv = gym.make_vec(
            env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
        )
    except (gym.error.Error, TypeError, ValueError) as exc:
        raise EvalError(f"cannot make {env_id!r} x {num_envs}: {exc}") from None
    runner = VectorChunkRunner(
        venv, chunk_policy, mode=mode, horizon=spec.t_pred, interp=spec.step, latency=latency
    )
    bar = tqdm(total=len(seeds), desc=f"eval x{num_envs}", disable=not progress)
    try:
        return runner.run(seeds, on_done=lambda: bar.update(1))
    finally:
        bar.close()
        venv.close()


def _summarise(policy: str, setting: tuple, seeds: list[int], reports: list[Any]) -> EvalSummary:
    env_id, _, start_stage, mode, latency = setting
    stage_names = list(reports[0].stages)
    if start_stage is not None:
        stage_names = stage_names[stage_names.index(start_stage) :]
    return EvalSummary(
        policy=policy,
        env_id=env_id,
        mode=mode,
        latency_s=float(latency),
        start_stage=start_stage,
        seeds=seeds,
        success=Rate.of([r.success for r in reports]),
        stages={s: Rate.of([r.stages[s] for r in reports]) for s in stage_names},
        jerk=float(np.mean([r.jerk for r in reports])),
        jerk_max=float(np.mean([r.jerk_max for r in reports])),
        switch_jump_mm=_nan_stat(np.nanmean, [r.switch_jump_mm for r in reports]),
        switch_jump_max_mm=_nan_stat(np.nanmax, [r.switch_jump_max_mm for r in reports]),
        first_switch_jump_mm=_nan_stat(np.nanmean, [r.first_switch_jump_mm for r in reports]),
        unstable=sum(r.unstable for r in reports),
        reports=[asdict(r) for r in reports],
    )


def _env_kwargs(spec: Any, env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """The evaluation env's keywords: the checkpoint's observation ones and ``env_kwargs``
    (``EvalError`` if those would change the observation)."""
    observation = spec.env_kwargs()
    clash = sorted(set(env_kwargs or {}) & set(observation))
    if clash:
        raise EvalError(f"env_kwargs cannot set the checkpoint's observation keywords {clash}")
    return {**observation, **(env_kwargs or {})}


def checkpoint_runner(
    chunk_policy: Any, mode: str, latency: float, env_kwargs: dict[str, Any] | None = None
) -> tuple[Any, Any]:
    """The env and chunk runner :func:`evaluate` runs a loaded checkpoint with (its task, its
    observation keywords and ``env_kwargs``), for a script that watches the episodes itself;
    ``chunk_policy`` is a :class:`~ec2c_gym.policies.checkpoint.CheckpointPolicy` or anything
    that behaves as one. Raises ``EvalError`` as :func:`evaluate` does for ``env_kwargs``."""
    spec = chunk_policy.spec
    return _runner(chunk_policy, spec.env_id, _env_kwargs(spec, env_kwargs), None, mode, latency)


def _runner(
    chunk_policy: Any,
    env_id: str,
    kwargs: dict[str, Any],
    start_stage: str | None,
    mode: str,
    latency: float,
    video: int = 0,
    human: bool = False,
) -> tuple[Any, Any]:
    """The evaluation env and the chunk runner of ``chunk_policy`` on it (``human``: shown in
    MuJoCo's viewer)."""

    spec = chunk_policy.spec
    env = _make_env(env_id, kwargs, start_stage, video, spec.wrap, human)
    runner = ChunkRunner(
        env, chunk_policy, mode=mode, horizon=spec.t_pred, interp=spec.step, latency=latency
    )
    return env, runner


def evaluate_block(
    policy: str, setting: tuple, device: str, seeds: list[int]
) -> list[dict[str, Any]]:
    """The episode reports of ``seeds`` (as dicts), from a fresh runner: a Ray task."""
    from ec2c_gym.policies.checkpoint import CheckpointPolicy

    one_thread()
    env, runner = _runner(CheckpointPolicy(policy, device=device), *setting)
    try:
        return [asdict(runner.run_episode(seed)) for seed in seeds]
    finally:
        env.close()


def _on_ray(
    address: str, policy: Path, setting: tuple, device: str, seeds: list[int], progress: bool
) -> list[Any]:
    """The episodes of ``seeds`` as Ray tasks of :data:`RAY_BLOCK` seeds, in seed order."""
    try:
        ray = connect(address)
    except ClusterError as exc:
        raise EvalError(str(exc)) from None
    reports: list[Any] = []
    with tqdm(
        total=len(seeds), desc=f"eval {policy.parent.name} (Ray)", disable=not progress
    ) as bar:
        blocks = in_blocks(ray, evaluate_block, seeds, RAY_BLOCK, str(policy), setting, device)
        for block in blocks:
            reports += [EpisodeReport(**r) for r in block]
            bar.update(len(block))
    return reports


def _make_env(
    env_id: str,
    kwargs: dict[str, Any],
    start_stage: str | None,
    video: int,
    wrap: Any = None,
    human: bool = False,
) -> Any:
    """The evaluation env: the checkpoint's observation (``wrap``: its memory), a stage start,
    a frame recorder or MuJoCo's viewer (``human``)."""
    render: dict[str, Any] = (
        {"render_mode": "rgb_array", "render_size": (240, 320)} if video else {}
    )
    if human:
        render = {"render_mode": "human"}
    try:
        env = gym.make(env_id, **kwargs, **render)
    except (gym.error.Error, TypeError, ValueError) as exc:
        raise EvalError(f"cannot make {env_id!r}: {exc}") from None
    if wrap is not None:
        env = wrap(env)
    if start_stage is not None:
        try:
            env = StageStart(env, start_stage)
        except ValueError as exc:
            raise EvalError(f"start_stage: {exc}") from None
    if video:
        env = FrameRecorder(env)
    return env


def _run(
    runner: Any,
    env: Any,
    seeds: list[int],
    video: int,
    out: Path | None,
    desc: str,
    progress: bool,
) -> list[Any]:
    """The episodes, in seed order; the first ``video`` of them written as GIFs into ``out``."""
    reports = []
    for i, seed in enumerate(tqdm(seeds, desc=desc, disable=not progress)):
        if video:
            env.recording = i < video
        reports.append(runner.run_episode(seed))
        if i < video:
            write_gif(out / f"video_{seed}.gif", env.take())  # type: ignore[operator]
    return reports


__all__ = [
    "EVAL_SEED_START",
    "EvalError",
    "EvalSummary",
    "Rate",
    "checkpoint_runner",
    "evaluate",
    "wilson",
]
