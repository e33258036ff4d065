"""The task view: everything a scripted operator may read of the episode it drives.

:class:`TaskView` is a protocol: the task (its ids, constants and accessors, e.g.
``view.task.hole_centre(view.record)``), the simulation state the task reads (an ``MjData``, or
a batch row with the same fields), the episode's task record, the arms, the control period in
seconds and the seed of the episode's generator. Every member is read live, so a view stays
valid across the resets and ``set_state`` calls of what it views. The single env
(:class:`~ec2c_gym.envs.base.EC2CEnv`) is one itself, a vector env's row
(``venv.row_view(i)``) and the observation-only beliefs (``envs.beliefs.BeliefView``) are the
others; ``ec2c_gym.envs.views.task_view`` turns what an operator is reset with (an env, a
wrapper, or a view) into its view.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from ec2c_gym.robot.arm import Arm
    from ec2c_gym.tasks.base import SimData, Task, TaskRecord


class TaskView(Protocol):
    """One episode as an operator sees it (read-only by contract; see the module docstring)."""

    @property
    def task(self) -> Task:
        """The task (ids resolved, accessors, constants)."""
        ...

    @property
    def data(self) -> SimData:
        """The simulation state: an ``MjData`` or a batch row with the fields the task reads."""
        ...

    @property
    def record(self) -> TaskRecord:
        """The episode's task record (raises ``RuntimeError`` before the first reset)."""
        ...

    @property
    def arms(self) -> Sequence[Arm]:
        """The arms, in action order."""
        ...

    @property
    def control_dt(self) -> float:
        """The control period (s)."""
        ...

    @property
    def np_random_seed(self) -> int | None:
        """The seed of the episode's generator, as gymnasium's ``Env.np_random_seed`` (None: the
        row has not been reset; -1: a generator that was not seeded by an int)."""
        ...


__all__ = ["TaskView"]
