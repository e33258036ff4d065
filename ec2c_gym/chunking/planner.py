"""Chunk policies derived from the scripted operators, for latency studies of chunked execution.

:class:`OperatorChunkPolicy` turns a :class:`ec2c_gym.operators.ScriptedOperator` (a class, a
factory or an instance) into a chunk policy for :class:`ec2c_gym.chunking.runner.ChunkRunner`.
Each inference returns a ``(horizon, 7 n_arms)`` chunk planned on a fork of the env brought to
the inference tick (``env.fork``, ``set_state(env.get_state())``; the real episode is never
touched): row ``j`` is the operator's command at tick ``(j + 1) * interp - 1``. ``policy(obs)``
plans from the current command (``obs["command"]`` is required); ``policy(obs, prefix=...,
mask=...)`` continues from the committed prefix and returns its rows unchanged. Bad horizons raise
``ValueError``, a non-operator ``TypeError``, planning before ``reset`` ``RuntimeError``.
:func:`operator_chunk_runner`, :func:`run_cell` (a :class:`CellResult`) and :func:`run_operator`
run the latency study's cells; :class:`CommandRecorder` and :func:`max_command_step` measure the
commanded TCP's tick-to-tick jumps. The planning procedure, what it models and what a plan costs:
``docs/chunking.md`` ("How the planner plans").
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, SupportsFloat, cast

import gymnasium as gym
import numpy as np

from ec2c_gym import _core
from ec2c_gym.chunking.report import EpisodeReport, motion_jerk
from ec2c_gym.chunking.runner import MODES, ChunkRunner
from ec2c_gym.envs.beliefs import believe_state, observed, perceived
from ec2c_gym.operators.base import ScriptedOperator, rollout
from ec2c_gym.operators.lookup import make_operator, operator_class
from ec2c_gym.operators.observed import ObservationOnly
from ec2c_gym.robot.checks import check_int

if TYPE_CHECKING:
    from ec2c_gym.envs.base import EC2CEnv

#: The paper's chunking: prediction horizon, execution horizon, control ticks per model step.
PAPER_HORIZON, PAPER_EXEC_HORIZON, PAPER_INTERP = 30, 15, 3


class TrueStart:
    """Where a plan starts: the real env's whole state, bit-exactly (the privileged planner)."""

    def reset(self, obs: dict[str, Any]) -> None:
        """A new episode begins with ``obs``."""

    def __call__(self, env: EC2CEnv, plan_env: EC2CEnv, obs: dict[str, Any]) -> None:
        plan_env.set_state(env.get_state())


class ObservedStart(TrueStart):
    """Where a plan starts: the inference tick as its observation shows it
    (:func:`ec2c_gym.envs.beliefs.believe_state`; the observation-only planner). What the
    beliefs keep from the episode's earlier inference frames (``Observed.kept``) carries from
    plan to plan, as a chunk policy's history would."""

    def reset(self, obs: dict[str, Any]) -> None:
        self.first_obs = obs
        self.first: np.ndarray | None = None
        self.kept: dict[str, np.ndarray] = {}

    def __call__(self, env: EC2CEnv, plan_env: EC2CEnv, obs: dict[str, Any]) -> None:
        if self.first is None:
            # The reset's observation, perceived once by the env it belongs to.
            self.first = perceived(env, self.first_obs)
        believe_state(env, plan_env, observed(env, obs, self.first, self.kept))


class OperatorChunkPolicy:
    """A chunk policy that plans each chunk by simulating a scripted operator forward.

    See the module docstring for the planning procedure. Call it as ChunkRunner does:
    ``reset(env, obs, info)`` at the start of every episode, then ``policy(obs)`` or
    ``policy(obs, prefix=prefix, mask=mask)`` (``"inpaint"``) at the inference tick, while
    ``env.unwrapped.data`` holds the state of that tick.

    Args:
        operator: a scripted operator class or factory (called once per episode), e.g.
            :class:`ec2c_gym.operators.ConveyorOperator`, or an instance (cloned per episode).
        horizon: H, model steps per chunk (the runner's ``horizon``).
        exec_horizon: E, model steps the runner executes per chunk (the runner's executor
            ``exec_horizon``: 1 for temporal ensembling).
        interp: k, control ticks per model step (the runner's ``interp``).
        continue_prefix: in ``"inpaint"`` mode, plan from the end of the committed prefix (the
            default, the paper's inpainting); ``False`` ignores the prefix (naive async).
        start: how the planning env is brought to the inference tick: :class:`TrueStart` (the
            default: the true state) or :class:`ObservedStart` (what the observation shows).
        pauses: the execution holds the command while it waits for each inference (``"sync"``):
            before every planned tick the operator is told the ticks left before the next hold
            (:meth:`~ec2c_gym.operators.base.ScriptedOperator.tell_pause`), counted from the plan's
            start in blocks of ``exec_horizon * interp``.

    Raises:
        ValueError: invalid horizons, or ``exec_horizon > horizon``.
    """

    def __init__(
        self,
        operator: type[ScriptedOperator] | Callable[[], Any] | ScriptedOperator,
        *,
        horizon: int = PAPER_HORIZON,
        exec_horizon: int = PAPER_EXEC_HORIZON,
        interp: int = PAPER_INTERP,
        continue_prefix: bool = True,
        start: TrueStart | None = None,
        pauses: bool = False,
    ) -> None:
        for name, value in (
            ("horizon", horizon),
            ("exec_horizon", exec_horizon),
            ("interp", interp),
        ):
            check_int(name, value, 1, error=ValueError)
        if exec_horizon > horizon:
            raise ValueError(f"exec_horizon ({exec_horizon}) must be <= horizon ({horizon})")
        if isinstance(operator, ScriptedOperator):
            proto = operator
            self._factory: Callable[[], ScriptedOperator] = proto.copy
        elif callable(operator):
            self._factory = operator
        else:
            raise TypeError(
                f"operator must be a ScriptedOperator, its class or a factory, got "
                f"{type(operator).__name__}"
            )
        self.horizon = horizon
        self.exec_horizon = exec_horizon
        self.interp = interp
        self.continue_prefix = bool(continue_prefix)
        self.start = TrueStart() if start is None else start
        self.pauses = bool(pauses)
        #: Plans made and the wall-clock seconds spent in them since construction.
        self.n_plans = 0
        self.plan_seconds = 0.0
        self._env: Any = None
        self._plan_env: Any = None
        self._fresh: Any = None
        self._snaps: dict[int, Any] | None = None

    # ------------------------------------------------------------------ episode
    def reset(self, env: gym.Env, obs: dict[str, Any], info: dict[str, Any]) -> None:
        """Start an episode on ``env`` (its state must be the one ``reset`` returned)."""
        u = cast("EC2CEnv", env.unwrapped)
        if self._env is not u or self._plan_env is None:
            # The planning copy renders nothing: cameras off.
            self._plan_env = u.fork(cameras=(), render_mode=None)
        self._env = u
        self.start.reset(obs)
        self.start(u, self._plan_env, obs)
        op = self._factory()
        if not isinstance(op, ScriptedOperator):
            raise TypeError(
                f"the operator factory must make ScriptedOperators (copy, set_command), got "
                f"{type(op).__name__}"
            )
        op.reset(self._plan_env, obs, info)
        self._fresh = op
        self._snaps = None

    # ------------------------------------------------------------------ planning
    def _step(self, action: np.ndarray) -> tuple[dict[str, Any], dict[str, Any], bool]:
        obs, _, terminated, truncated, info = self._plan_env.step(action)
        return obs, info, not (terminated or truncated)

    def __call__(
        self,
        obs: dict[str, Any],
        prefix: np.ndarray | None = None,
        mask: np.ndarray | None = None,
    ) -> np.ndarray:
        if self._env is None:
            raise RuntimeError("call reset(env, obs, info) before planning")
        if "command" not in obs:
            raise ValueError(
                "OperatorChunkPolicy needs obs['command'] (obs_mode 'C' or 'EC') to know the "
                "current command"
            )
        t_start = time.perf_counter()
        plan_env = self._plan_env
        h, k = self.horizon, self.interp
        # The planning env forks the real one's state (physics, task record, stack), or what
        # the observation shows of it.
        self.start(self._env, plan_env, obs)
        current = np.asarray(obs["command"], dtype=np.float64)[-1].reshape(-1).copy()
        dim = current.shape[0]
        p_obs = obs
        _, p_info = plan_env.last_step()
        alive = True

        chunk = np.empty((h, dim))
        n_c = 0
        start = current
        if prefix is not None and mask is not None and self.continue_prefix:
            prefix = np.asarray(prefix, dtype=np.float64).reshape(h, dim)
            valid = np.asarray(mask, dtype=np.float64).reshape(h) > 0.5
            n_c = int(valid.sum())
            if not valid[:n_c].all():
                raise ValueError("mask must mark a leading block of committed model steps")
            prev = current
            for j in range(n_c):
                for r in range(k):
                    w = (r + 1) / k
                    if alive:
                        p_obs, p_info, alive = self._step((1.0 - w) * prev + w * prefix[j])
                prev = prefix[j]
            chunk[:n_c] = prefix[:n_c]
            if n_c:
                start = prefix[n_c - 1].copy()

        resume = self.exec_horizon + n_c
        if self._snaps is None:
            op = self._fresh.copy()
        else:
            # The snapshot where the previous plan reached model step `resume` (clamped to what
            # it planned: a previous inpainting plan has none before its own committed steps).
            keys = sorted(self._snaps)
            key = min(max(resume, keys[0]), keys[-1])
            op = self._snaps[key].copy()
        op.set_command(start)
        snaps = {n_c: op.copy()}
        block = self.exec_horizon * k
        for j in range(n_c, h):
            for r in range(k):
                if self.pauses:
                    op.tell_pause(block - ((j - n_c) * k + r) % block, block)
                cmd = np.array(op(p_obs, p_info), dtype=np.float64).reshape(dim)
                if alive:
                    p_obs, p_info, alive = self._step(cmd)
            chunk[j] = cmd
            snaps[j + 1] = op.copy()
        self._snaps = snaps
        self.n_plans += 1
        self.plan_seconds += time.perf_counter() - t_start
        return chunk


# ---------------------------------------------------------------------------------- recording
class CommandRecorder(gym.Wrapper):
    """Records every action sent through ``step`` (reset clears the record).

    :attr:`commands` is the list of actions of the current episode, one per control tick.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.commands: list[np.ndarray] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.commands = []
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        self.commands.append(np.array(action, dtype=np.float64))
        return self.env.step(action)


def max_command_step(commands: Iterable[np.ndarray], n_arms: int = 1) -> float:
    """The largest change of the commanded TCP position between two consecutive ticks (m)."""
    c = np.asarray(list(commands), dtype=np.float64)
    if len(c) < 2:
        return 0.0
    xyz = c.reshape(len(c), n_arms, 7)[:, :, :3]
    return float(np.linalg.norm(np.diff(xyz, axis=0), axis=-1).max())


# ---------------------------------------------------------------------------------- runners
def operator_chunk_runner(
    env: gym.Env,
    operator: type[ScriptedOperator] | Callable[[], Any] | ScriptedOperator,
    mode: str,
    latency: float | _core.LatencyModel,
    *,
    horizon: int = PAPER_HORIZON,
    exec_horizon: int | None = None,
    interp: int = PAPER_INTERP,
    seed: int = 0,
    ensemble_m: float = 0.01,
    start: TrueStart | None = None,
) -> tuple[ChunkRunner, OperatorChunkPolicy]:
    """A :class:`ChunkRunner` driving an :class:`OperatorChunkPolicy` with matching horizons.

    ``exec_horizon=None`` picks the executor's default (15, or 1 for temporal ensembling);
    ``start`` is the policy's (:class:`OperatorChunkPolicy`); in ``"sync"`` the policy knows
    that the execution pauses (its ``pauses``).
    Returns the runner and its policy (for :attr:`OperatorChunkPolicy.plan_seconds`).
    """
    policy = OperatorChunkPolicy(
        operator, horizon=horizon, exec_horizon=1, interp=interp, start=start,
        pauses=mode == "sync",
    )  # fmt: skip
    runner = ChunkRunner(
        env,
        policy,
        mode=mode,
        horizon=horizon,
        exec_horizon=exec_horizon,
        interp=interp,
        latency=latency,
        seed=seed,
        ensemble_m=ensemble_m,
    )
    policy.exec_horizon = runner.executor.exec_horizon
    return runner, policy


@dataclass
class CellResult:
    """One (env, mode, latency) cell of a latency study.

    Attributes:
        env_id, mode, latency_s: the cell.
        reports: one :class:`EpisodeReport` per episode, in seed order.
        max_command_steps: per episode, the largest tick-to-tick change of the commanded TCP
            position (m): a chunk-switch discontinuity shows up here.
        seconds: wall-clock time of the cell.
        plan_seconds, n_plans: time spent planning and plans made.
    """

    env_id: str
    mode: str
    latency_s: float
    reports: list[EpisodeReport] = field(default_factory=list)
    max_command_steps: list[float] = field(default_factory=list)
    seconds: float = 0.0
    plan_seconds: float = 0.0
    n_plans: int = 0

    @property
    def successes(self) -> int:
        return sum(r.success for r in self.reports)

    @property
    def episodes(self) -> int:
        return len(self.reports)

    @property
    def mean_jerk(self) -> float:
        """Mean over episodes of each episode's mean jerk (m/s^3)."""
        vals = [r.jerk for r in self.reports if math.isfinite(r.jerk)]
        return float(np.mean(vals)) if vals else math.nan


def run_cell(
    env_id: str,
    mode: str,
    latency_s: float,
    seeds: Iterable[int],
    *,
    env_kwargs: dict[str, Any] | None = None,
    on_episode: Callable[[EpisodeReport], None] | None = None,
) -> CellResult:
    """Runs the operator chunk policy of ``env_id`` in ``mode`` at a fixed latency (s)."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    t = time.perf_counter()
    env = CommandRecorder(gym.make(env_id, **(env_kwargs or {})))
    runner, policy = operator_chunk_runner(env, operator_class(env_id), mode, float(latency_s))
    n_arms = cast("EC2CEnv", env.unwrapped).n_arms
    cell = CellResult(env_id, mode, float(latency_s))
    for seed in seeds:
        report = runner.run_episode(int(seed))
        cell.reports.append(report)
        cell.max_command_steps.append(max_command_step(env.commands, n_arms))
        if on_episode is not None:
            on_episode(report)
    env.close()
    cell.seconds = time.perf_counter() - t
    cell.plan_seconds = policy.plan_seconds
    cell.n_plans = policy.n_plans
    return cell


def run_operator(
    env_id: str, seeds: Iterable[int], *, env_kwargs: dict[str, Any] | None = None
) -> CellResult:
    """The scripted operator itself, one command per tick (no chunking): the reference.

    Its jerk is computed as for the chunked runs (:func:`~ec2c_gym.chunking.runner.motion_jerk`
    of the executed TCP positions, including the reset pose).
    """

    t = time.perf_counter()
    env = gym.make(env_id, **(env_kwargs or {}))
    u = cast("EC2CEnv", env.unwrapped)
    cell = CellResult(env_id, "operator", 0.0)
    n = u.n_arms
    for seed in seeds:
        ep = rollout(env, operator_class(env_id)(), int(seed))
        assert ep.initial_execution is not None  # rollout sets it from the reset info
        positions = np.stack([ep.initial_execution, *ep.executions]).reshape(-1, n, 7)[:, :, :3]
        jerk, jerk_max = motion_jerk(positions, u.control_dt)
        cell.reports.append(
            EpisodeReport(
                seed=int(seed),
                mode="operator",
                success=ep.success,
                stages={k: bool(v) for k, v in ep.stages.items()},
                steps=ep.steps,
                jerk=jerk,
                jerk_max=jerk_max,
                n_inferences=0,
                mean_latency_ticks=math.nan,
                unstable=ep.unstable,
            )
        )
        cell.max_command_steps.append(max_command_step(ep.actions, n))
    env.close()
    cell.seconds = time.perf_counter() - t
    return cell


def observation_only_expert(
    env_id: str, t_pred: int, interp: int, mode: str
) -> OperatorChunkPolicy:
    """The ceilings' observed chunked planner of ``env_id``: the task's scripted operator
    reading the observation only (:class:`~ec2c_gym.operators.observed.ObservationOnly`),
    planning each chunk on :class:`ObservedStart`; DAgger's expert and the recorder's
    (``ec2c-gym record --expert``). Its ``exec_horizon`` is set by the runner it plans for."""
    return OperatorChunkPolicy(
        lambda: ObservationOnly(make_operator(env_id)),
        horizon=t_pred,
        exec_horizon=1,
        interp=interp,
        start=ObservedStart(),
        pauses=mode == "sync",
    )


__all__ = [
    "PAPER_EXEC_HORIZON",
    "PAPER_HORIZON",
    "PAPER_INTERP",
    "CellResult",
    "CommandRecorder",
    "ObservedStart",
    "OperatorChunkPolicy",
    "TrueStart",
    "max_command_step",
    "observation_only_expert",
    "operator_chunk_runner",
    "run_cell",
    "run_operator",
]
