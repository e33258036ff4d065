"""One simulation seen as a task view: a single env's, and a vector env's row as an ``MjData``.

* :class:`BatchRow` holds row ``i`` of the ``mujoco.batch.Batch`` arrays that the task's
  accessors and the scripted operators read (:data:`ROW_FIELDS`), as views: it follows the
  batch without copying. (The compiled task hooks read the whole (N, ...) arrays at once.)
* :class:`RowEpisode` is what the row's current episode was reset with: its task record (a
  view of the row's record vectors), its controller settings and its seed. The vector env
  updates it in place at every reset.
* :class:`EnvView` is a single env's :class:`~ec2c_gym.tasks.view.TaskView`
  (``env.task_view()``).
* :class:`RowView` is the row's :class:`~ec2c_gym.tasks.view.TaskView`: the task, the
  :class:`BatchRow`, the :class:`RowEpisode`'s record and seed, the arms and control period, so
  that a scripted operator drives a row as it drives a single env.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ec2c_gym.robot.arm import Arm
from ec2c_gym.tasks.base import Task, TaskRecord
from ec2c_gym.tasks.view import TaskView

if TYPE_CHECKING:
    import mujoco

    from ec2c_gym.envs.base import EC2CEnv

#: MjData fields the task hooks, the task's accessors and the operators read.
ROW_FIELDS = (
    "qpos",
    "qvel",
    "ctrl",
    "mocap_pos",
    "mocap_quat",
    "eq_active",
    "xpos",
    "xmat",
    "site_xpos",
    "site_xmat",
    "geom_xpos",
    "geom_xmat",
    "sensordata",
    "cam_xpos",
    "cam_xmat",
)


class BatchRow:
    """Row ``i`` of a batch's arrays (``arrays[name]``, shape (N, ...)) seen as an ``MjData``."""

    __slots__ = ROW_FIELDS

    def __init__(self, arrays: dict[str, np.ndarray], i: int) -> None:
        for name in ROW_FIELDS:
            setattr(self, name, arrays[name][i])


@dataclass
class RowEpisode:
    """What a row's current episode was reset with (None before the first reset)."""

    record: TaskRecord | None = None
    controller: Any = None
    #: The episode's hidden contact parameters (:class:`~ec2c_gym.tasks.hidden.HiddenDraw`).
    hidden: Any = None
    seed: int | None = None


class RowView(TaskView):
    """Row ``i`` of a vector env as a task view (read live: the row follows its resets)."""

    def __init__(
        self, task: Task, arms: Sequence[Arm], dt: float, data: BatchRow, episode: RowEpisode
    ) -> None:
        self._task, self._arms, self._dt = task, tuple(arms), float(dt)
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
    def dt(self) -> float:
        return self._dt

    @property
    def seed(self) -> int | None:
        return self._episode.seed


class EnvView(TaskView):
    """A single env as a :class:`~ec2c_gym.tasks.view.TaskView`."""

    def __init__(self, env: EC2CEnv) -> None:
        self._env = env

    @property
    def task(self) -> Task:
        return self._env.task

    @property
    def data(self) -> mujoco.MjData:
        return self._env.data

    @property
    def record(self) -> TaskRecord:
        record = self._env.record
        if record is None:
            raise RuntimeError("the env has not been reset yet")
        return record

    @property
    def arms(self) -> Sequence[Arm]:
        return self._env.arms

    @property
    def dt(self) -> float:
        return self._env.control_dt

    @property
    def seed(self) -> int | None:
        return self._env.np_random_seed


__all__ = ["ROW_FIELDS", "BatchRow", "EnvView", "RowEpisode", "RowView"]
