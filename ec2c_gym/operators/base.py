"""Scripted teleoperators: privileged experts that compensate for the servo like a human.

An operator is a callable ``operator(obs, info) -> action`` that is reset with the env it
drives (or a task view). It reads the episode only through its
:class:`~ec2c_gym.tasks.view.TaskView` (the task's accessors on the view's data and record): a
privileged view stands in for a human with a side view, who knows where things really are.
:func:`rollout` runs one episode and records what a dataset needs.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.episode import run_episode
from ec2c_gym.robot.checks import check_int
from ec2c_gym.tasks.view import TaskView


class ScriptedOperator:
    """Base class of the task operators.

    An operator keeps its current command in ``cmd`` (an array in action order; the bimanual
    operator a dict of per-arm arrays, which overrides :meth:`set_command`).
    """

    cmd: Any
    #: The view of the episode being driven (set by :meth:`reset`).
    view: TaskView
    #: Free-space transit phases, where a supervisor may displace the path (the human model's
    #: perturbation): tuples (phase attribute, phases, arm index).
    transit_phases: ClassVar[tuple[tuple[str, tuple[str, ...], int], ...]] = ()
    #: Fine closed-loop phases: a human with a loop delay waits for the hand to arrive before
    #: starting them and corrects more slowly in them (the human model): tuples (phase
    #: attribute, phases).
    fine_phases: ClassVar[tuple[tuple[str, tuple[str, ...]], ...]] = ()

    def reset(self, env: gym.Env | TaskView, obs: dict[str, Any], info: dict[str, Any]) -> None:
        """Start an episode on ``env`` (an env, a wrapper or a task view; see
        :func:`~ec2c_gym.envs.views.task_view`) from its reset's ``obs`` and ``info``."""
        raise NotImplementedError

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        raise NotImplementedError

    @property
    def ballistic(self) -> bool:
        """Whether the operator is executing a practised ballistic motion (a throw): a
        feed-forward program that a human's tracking smoothing does not apply to."""
        return False

    def apply_variation(self, variation: Any) -> None:
        """Take a person's per-episode variation of the script
        (:class:`~ec2c_gym.operators.human.OperatorVariation`) for the next episodes; the base
        operator has nothing to vary. Called by the human model before :meth:`reset`."""

    def episode_stats(self) -> dict[str, Any]:
        """Counts of the episode so far worth recording (retries, corrections); none here."""
        return {}

    def settings(self) -> dict[str, Any]:
        """The operator's choices worth recording beside its name (JSON-ready: PlugBlind's
        correction); none here."""
        return {}

    @property
    def name(self) -> str:
        """The scripted operator's class name, as recordings name it (a model of a person
        driving an operator names the operator)."""
        return type(self).__name__

    def episode_params(self) -> dict[str, Any] | None:
        """The person model's draws for the episode (JSON-ready); None for a bare operator."""
        return None

    def copy(self) -> ScriptedOperator:
        """An independent copy (phase, timers, command, random state); the view of the env it
        drives is shared, not copied. A planner forks operators with it."""
        return copy.deepcopy(self, self.shared())

    def shared(self) -> dict[int, Any]:
        """What a copy shares with this operator instead of copying (a ``deepcopy`` memo): the
        view of the env it drives and the view's task."""
        view = self.__dict__.get("view")
        return {} if view is None else {id(view): view, id(view.task): view.task}

    def set_command(self, command: np.ndarray) -> None:
        """Replace the current command (action order, as the env takes it)."""
        self.cmd = np.asarray(command, dtype=np.float64).reshape(np.shape(self.cmd)).copy()

    #: Control ticks until the execution next holds the command (the sync protocol's wait for
    #: an inference) and the ticks between two holds; None: it never holds (one command a
    #: tick, inpainting).
    ticks_to_pause: int | None = None
    pause_period: int | None = None

    def tell_pause(self, ticks: int | None, period: int | None = None) -> None:
        """Say how many control ticks remain before the execution holds the command, and how
        many run between two holds (a chunk planner that knows its protocol calls it before
        every tick it plans; None, None: no holds); an operator with a motion that a hold would
        spoil (the toss's swing) may wait for a chunk it fits in. ``ValueError`` for counts
        that are not whole ticks, ``1 <= ticks <= period``."""
        if ticks is None:
            self.ticks_to_pause = self.pause_period = None
            return
        ticks = check_int("ticks", ticks, 1, error=ValueError)
        period = ticks if period is None else check_int("period", period, 1, error=ValueError)
        if ticks > period:
            raise ValueError(f"ticks ({ticks}) must be <= period ({period})")
        self.ticks_to_pause, self.pause_period = ticks, period


def move_toward(current: np.ndarray, goal: np.ndarray, max_step: float) -> np.ndarray:
    """Step ``current`` toward ``goal`` by at most ``max_step`` (Euclidean)."""
    delta = goal - current
    dist = float(np.linalg.norm(delta))
    if dist <= max_step:
        return goal.copy()
    return current + delta * (max_step / dist)


@dataclass
class Episode:
    """What one rollout produced, tick by tick (index t = after the t-th step)."""

    seed: int
    #: The execution pose at reset (before the first step).
    initial_execution: np.ndarray | None = None
    actions: list[np.ndarray] = field(default_factory=list)
    commands: list[np.ndarray] = field(default_factory=list)
    executions: list[np.ndarray] = field(default_factory=list)
    mismatches: list[np.ndarray] = field(default_factory=list)
    wrenches: list[np.ndarray] = field(default_factory=list)
    stages: dict[str, bool] = field(default_factory=dict)
    success: bool = False
    steps: int = 0
    unstable: bool = False


def rollout(
    env: gym.Env,
    policy: Any,
    seed: int,
    *,
    record: bool = True,
    on_step: Any = None,
) -> Episode:
    """Run one episode of ``policy`` (an operator, or anything with ``(obs, info) -> action``).

    :func:`ec2c_gym.envs.episode.run_episode` with a recorder of the trajectory: ``policy.reset(env,
    obs, info)`` is called first if it exists; ``on_step(env, obs, info)`` after every step
    (e.g. to grab video frames). Stage flags are accumulated: a stage counts once it has been
    reached during the episode.
    """
    ep = Episode(seed=seed)

    def hook(obs: Any, info: Any, action: Any, next_obs: Any, next_info: Any) -> None:
        if record:
            ep.actions.append(np.asarray(action, dtype=np.float64).copy())
            ep.commands.append(next_info["command"])
            ep.executions.append(next_info["execution"])
            ep.mismatches.append(next_info["mismatch"])
            ep.wrenches.append(next_info["tcp_wrench"])
        if on_step is not None:
            on_step(env, next_obs, next_info)

    out = run_episode(env, policy, seed, on_step=hook)
    ep.initial_execution = out.first_info["execution"]
    ep.stages, ep.success, ep.steps, ep.unstable = out.stages, out.success, out.steps, out.unstable
    return ep


class Replay:
    """Open-loop replay of a recorded trajectory as commands (for the E2E/E2C comparison)."""

    def __init__(self, trajectory: list[np.ndarray]) -> None:
        if not trajectory:
            raise ValueError("trajectory is empty")
        self._traj = [np.asarray(a, dtype=np.float64) for a in trajectory]
        self._t = 0

    def reset(self, env: gym.Env, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self._t = 0

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        a = self._traj[min(self._t, len(self._traj) - 1)]
        self._t += 1
        return a
