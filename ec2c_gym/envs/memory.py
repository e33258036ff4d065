"""A policy's memory of its own observations: :class:`ObservationMemory` and :func:`memory_offsets`.

A policy with one tick of history cannot keep what the observation-only operator keeps
(PlugBlind's holes before the flange hid them, Wipe's felt pad drop). A memory holds ``frames``
earlier ticks, ``stride`` apart (t - k * stride, k = 1 .. frames, oldest first), each the I/O's
latest state row (E, C or both) then the task state, or the task state alone (``of="task"``:
past commands predict the next ones so well that a policy remembering them stops reading the
scene). Before tick 0 a frame repeats the first observation, as LeRobot pads a window. The env
side is :class:`ObservationMemory` (``obs["memory"]``); the recording side
:class:`~ec2c_gym.datasets.training_view.TrainingView`'s ``memory*`` arguments, at
:func:`memory_offsets`. A keyframe memory, :class:`KeptEstimate` (``obs["kept"]``), holds what
the task's observer keeps by its own rule (:meth:`~ec2c_gym.tasks.base.Task.keep`: PlugBlind's
hole estimate of the latest frame that showed the holes clear); :func:`kept_track` is its
recording side. Both follow the task state in ``observation.environment_state``; only what the
env observed enters. Bad sizes, or an env without the columns, raise ValueError.
"""

from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ec2c_gym.robot.checks import check_int

#: The observation columns whose latest row a memory frame holds, per ``obs_mode``.
MEMORY_COLUMNS = {"E": ("execution",), "C": ("command",), "EC": ("execution", "command")}
#: Frames a memory may hold.
MAX_FRAMES = 64
#: Control ticks between frames, at most (10 s at 60 Hz).
MAX_STRIDE = 600
#: What a frame holds: the I/O's state row and the task state, or the task state alone.
MEMORY_OF = ("all", "task")


def check_memory(
    frames: int, stride: int, of: str = "all", error: type[Exception] = ValueError
) -> None:
    """``frames`` in [0, MAX_FRAMES] (0: no memory), ``stride`` in [1, MAX_STRIDE] and ``of``
    in :data:`MEMORY_OF`."""
    check_int("memory", frames, 0, MAX_FRAMES, error=error)
    check_int("memory_stride", stride, 1, MAX_STRIDE, error=error)
    if of not in MEMORY_OF:
        raise error(f"memory_of must be one of {', '.join(MEMORY_OF)}, got {of!r}")


def memory_offsets(frames: int, stride: int) -> list[int]:
    """The memory's frame offsets from tick t, oldest first: ``-frames * stride .. -stride``."""
    return [-(frames - i) * stride for i in range(frames)]


class ObservationMemory(gym.ObservationWrapper):
    """Adds ``obs["memory"]``: ``frames`` earlier ticks of ``columns`` and the task state.

    Args:
        env: an env observing ``columns`` and ``task_state``.
        frames: earlier ticks held (>= 1).
        stride: control ticks between them.
        columns: observation keys whose latest row a frame holds before the task state
            (:data:`MEMORY_COLUMNS`; none: the task state alone).
    """

    def __init__(
        self, env: gym.Env, frames: int, stride: int, columns: tuple[str, ...] = ("execution",)
    ) -> None:
        super().__init__(env)
        check_memory(frames, stride)
        if frames == 0:
            raise ValueError("memory must hold at least one frame")
        space = env.observation_space
        assert isinstance(space, spaces.Dict)
        missing = [k for k in (*columns, "task_state") if k not in space.spaces]
        if missing:
            raise ValueError(f"a memory needs the env to observe {missing}")
        widths = [int(space[k].shape[-1]) for k in (*columns, "task_state")]  # type: ignore[index]
        self.frames, self.stride, self.columns = int(frames), int(stride), tuple(columns)
        self._row = np.zeros(sum(widths))
        self._ring = np.zeros((self.frames * self.stride + 1, self._row.size))
        self._tick = 0
        shape = (self.frames * self._row.size,)
        self.observation_space = spaces.Dict(
            {**space.spaces, "memory": spaces.Box(-np.inf, np.inf, shape, np.float64)}
        )

    def reset(self, **kwargs: Any) -> tuple[dict[str, Any], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._ring[:] = self._frame(obs)
        self._tick = 0
        return self.observation(obs), info

    def step(self, action: Any) -> tuple[dict[str, Any], Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._tick += 1
        self._ring[self._tick % len(self._ring)] = self._frame(obs)
        return self.observation(obs), reward, terminated, truncated, info

    def _frame(self, obs: dict[str, Any]) -> np.ndarray:
        parts = [np.asarray(obs[k])[-1] for k in self.columns] + [obs["task_state"]]
        return np.concatenate(parts, out=self._row)

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        ticks = self._tick + np.asarray(memory_offsets(self.frames, self.stride))
        return {**observation, "memory": self._ring[ticks % len(self._ring)].reshape(-1)}


class KeptEstimate(gym.ObservationWrapper):
    """Adds ``obs["kept"]``: what the task's observer keeps from the episode's task states so
    far (:meth:`~ec2c_gym.tasks.base.Task.keep`, updated every tick; PlugBlind: the hole centre
    estimate of the latest frame that showed the holes clear of the occlusion), a keyframe
    memory of the policy's own observations. ``ValueError`` for an env without a task state or
    whose task keeps nothing."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        u: Any = env.unwrapped
        self.task = _keeping(u.scene.task, u.spec.id if u.spec else type(u).__name__)
        width = int(self.task.kept_width)
        space = env.observation_space
        assert isinstance(space, spaces.Dict)
        if "task_state" not in space.spaces:
            raise ValueError("a kept estimate needs the env to observe its task_state")
        self.observation_space = spaces.Dict(
            {**space.spaces, "kept": spaces.Box(-np.inf, np.inf, (width,), np.float64)}
        )
        self._kept: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[dict[str, Any], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._kept = self.task.keep(np.asarray(obs["task_state"]), None)
        return self.observation(obs), info

    def step(self, action: Any) -> tuple[dict[str, Any], Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._kept = self.task.keep(np.asarray(obs["task_state"]), self._kept)
        return self.observation(obs), reward, terminated, truncated, info

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        return {**observation, "kept": np.array(self._kept, dtype=np.float64)}


def _keeping(task: Any, name: str) -> Any:
    if not task.kept_width:
        raise ValueError(f"{name} keeps nothing a policy lacks: it has no kept estimate")
    return task


def kept_task(env_id: str) -> Any:
    """The bound task of ``env_id`` (an env's ``unwrapped.scene.task``) for :func:`kept_track`;
    ``ValueError`` if it keeps nothing."""
    env = gym.make(env_id)
    try:
        return _keeping(cast(Any, env.unwrapped).scene.task, env_id)
    finally:
        env.close()


def kept_track(task: Any, task_states: np.ndarray, episode_starts: np.ndarray) -> np.ndarray:
    """:class:`KeptEstimate`'s ``obs["kept"]`` at every row of recorded ``task_states``
    ``(N, n)``, its episodes' first rows flagged in ``episode_starts`` ``(N,)`` (a recording's
    frames in order): the training side of the same rule."""
    out = np.empty((len(task_states), int(task.kept_width)))
    kept = None
    for i, (state, first) in enumerate(zip(task_states, episode_starts, strict=True)):
        kept = task.keep(np.asarray(state, np.float64), None if first else kept)
        out[i] = kept
    return out


__all__ = [
    "MAX_FRAMES",
    "MAX_STRIDE",
    "MEMORY_COLUMNS",
    "MEMORY_OF",
    "KeptEstimate",
    "ObservationMemory",
    "check_memory",
    "kept_task",
    "kept_track",
    "memory_offsets",
]
