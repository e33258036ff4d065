"""A vector env's row as an ``MjData`` and as a task view, and what an operator's view is.

* :class:`BatchRow` holds row ``i`` of the ``mujoco.batch.Batch`` arrays that the task's
  accessors and the scripted operators read (:data:`ROW_FIELDS`), as views: it follows the
  batch without copying. (The compiled task hooks read the whole (N, ...) arrays at once.)
* :class:`RowEpisode` is what the row's current episode was reset with: its task record (a
  view of the row's record vectors), its controller settings and its seed. The vector env
  updates it in place at every reset.
* :class:`RowView` is the row's :class:`~ec2c_gym.tasks.view.TaskView`: the task, the
  :class:`BatchRow`, the :class:`RowEpisode`'s record and seed, the arms and control period, so
  that a scripted operator drives a row as it drives a single env (which is a task view
  itself).
* :func:`task_view` is the view an operator reads of what it is reset with (:func:`base_env`
  the EC2C env under a wrapper).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.robot.arm import Arm
from ec2c_gym.robot.config import ControllerConfig
from ec2c_gym.tasks.base import SimData, Task, TaskRecord
from ec2c_gym.tasks.hidden import HiddenDraw
from ec2c_gym.tasks.view import TaskView

#: The MjData fields a row holds: what the task hooks, the task's accessors and the operators
#: read (:class:`~ec2c_gym.tasks.base.SimData`'s, in its order).
ROW_FIELDS: tuple[str, ...] = tuple(SimData.__annotations__)


class BatchRow:
    """Row ``i`` of a batch's arrays (``arrays[name]``, shape (N, ...)) seen as an ``MjData``:
    a :class:`~ec2c_gym.tasks.base.SimData` (its fields, declared again for the type checker,
    which cannot see ``__init__``'s)."""

    __slots__ = ROW_FIELDS
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    eq_active: np.ndarray
    xpos: np.ndarray
    xmat: np.ndarray
    site_xpos: np.ndarray
    site_xmat: np.ndarray
    geom_xpos: np.ndarray
    geom_xmat: np.ndarray
    sensordata: np.ndarray
    cam_xpos: np.ndarray
    cam_xmat: np.ndarray

    def __init__(self, arrays: dict[str, np.ndarray], i: int) -> None:
        for name in ROW_FIELDS:
            setattr(self, name, arrays[name][i])


@dataclass
class RowEpisode:
    """What a row's current episode was reset with (None before the first reset)."""

    record: TaskRecord | None = None
    controller: ControllerConfig | None = None
    #: The episode's hidden contact parameters (None also where they are nominal).
    hidden: HiddenDraw | None = None
    seed: int | None = None


class RowView:
    """Row ``i`` of a vector env as a task view (read live: the row follows its resets)."""

    def __init__(
        self,
        task: Task,
        arms: Sequence[Arm],
        control_dt: float,
        data: BatchRow,
        episode: RowEpisode,
    ) -> None:
        self._task, self._arms, self._control_dt = task, tuple(arms), float(control_dt)
        self._data, self._episode = data, episode

    @property
    def task(self) -> Task:
        return self._task

    @property
    def data(self) -> BatchRow:
        return self._data

    @property
    def record(self) -> TaskRecord:
        if self._episode.record is None:
            raise RuntimeError("the row has not been reset yet")
        return self._episode.record

    @property
    def arms(self) -> tuple[Arm, ...]:
        return self._arms

    @property
    def control_dt(self) -> float:
        return self._control_dt

    @property
    def np_random_seed(self) -> int | None:
        return self._episode.seed


def base_env(env: gym.Env) -> EC2CEnv:
    """The EC2C env under ``env`` (``env.unwrapped``; ``TypeError`` for another env)."""
    base = env.unwrapped
    if not isinstance(base, EC2CEnv):
        raise TypeError(f"{type(base).__name__} is not an EC2C env: it has no task view")
    return base


def task_view(env: gym.Env | TaskView) -> TaskView:
    """The view an operator reads: ``env`` itself if it is a view that is no env, else its base
    env (:func:`base_env`: any EC2C env, wrapped or not, is its own view)."""
    return base_env(env) if isinstance(env, gym.Env) else env


__all__ = ["ROW_FIELDS", "BatchRow", "RowEpisode", "RowView", "base_env", "task_view"]
