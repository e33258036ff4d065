"""An episode as the policy's observation shows it: beliefs, not the simulator's truth.

* :class:`BeliefView` is the observation-only :class:`~ec2c_gym.tasks.view.TaskView`: its
  ``data`` is a scratch ``MjData`` and its ``record`` a scratch record, both rewritten from every
  observation by the task's belief hook (:meth:`~ec2c_gym.tasks.base.Task.believe`: objects at
  the task state's estimates, fixtures and mechanism states from what it shows), then the
  kinematics, so that the task's accessors (``task.prong_tips(view.data)``,
  ``task.hole_centre(view.record)``, ...) read beliefs. :attr:`BeliefView.info` is the part of
  an ``info`` the observation holds: the latest C, E, their mismatch, and where the task has a
  law for it (:attr:`~ec2c_gym.tasks.base.Task.force_law`) the contact force the servo's offset
  implies as ``tcp_wrench`` (the wrench sensor itself is in no policy's observation).
* :func:`believe_state` brings a planning fork to an inference tick as the observation shows it
  (the observation-only chunked ceiling plans on it). What the beliefs cannot hold:
  ``docs/operators.md`` ("The observation-only view").
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.views import base_env
from ec2c_gym.robot.constants import WRENCH_DIM
from ec2c_gym.tasks.base import Task, TaskRecord
from ec2c_gym.tasks.observed import Observed, check, felt_force


class BeliefView:
    """A single env's episode as its observations show it (see the module docstring): the
    env as a task view with ``data`` and ``record`` replaced by beliefs (task, arms, control
    period and seed are the env's).

    Made from an env (wrapped or not) and kept current with :meth:`observe`, called with the
    reset's observation first and then with every step's, before the operator reads it.
    """

    def __init__(self, env: gym.Env) -> None:
        self._env = base = base_env(env)
        self.task, self.arms, self.control_dt = base.task, base.arms, base.control_dt
        self._data = mujoco.MjData(base.model)
        self._record: TaskRecord | None = None
        self._first: np.ndarray | None = None
        self._kept: dict[str, np.ndarray] = {}
        self._info: dict[str, Any] = {}

    def observe(
        self,
        obs: dict[str, Any],
        *,
        first: bool = False,
        kept: dict[str, np.ndarray] | None = None,
    ) -> Observed:
        """Rewrite the beliefs from ``obs`` (``first``: the reset's observation, which starts
        the episode). ``kept`` is the episode's memory of earlier frames that the belief hook
        reads and updates (``Observed.kept``): an operator copied mid-episode passes its own;
        None: the view's, emptied by ``first``. Returns the belief hook's input."""
        env, m, d = self._env, self._env.model, self._data
        if first or self._first is None:
            self._first, self._kept = perceived(env, obs), {}
            mujoco.mj_resetDataKeyframe(m, d, env.scene.home_key)
        seen = observed(env, obs, self._first, self._kept if kept is None else kept)
        record = self._record = env.task.new_record()
        env.task.believe(m, d, record, seen)
        mujoco.mj_kinematics(m, d)
        self._info = observed_info(seen, env.task, env.n_arms)
        return seen

    @property
    def np_random_seed(self) -> int:
        """The env's generator's seed (it changes with the env's seeded resets)."""
        return self._env.np_random_seed

    @property
    def info(self) -> dict[str, Any]:
        """What an ``info`` holds that the observation shows (see the module docstring)."""
        return self._info

    @property
    def data(self) -> mujoco.MjData:
        return self._data

    @property
    def record(self) -> TaskRecord:
        if self._record is None:
            raise RuntimeError("the belief view has observed nothing yet")
        return self._record


def perceived(env: EC2CEnv, obs: dict[str, Any]) -> np.ndarray:
    """``obs``'s task state as an observer uses it: :meth:`~ec2c_gym.tasks.base.Task.perceived`
    (each camera's calibration cancelled near the grippers it sees) under the camera model; as
    it is under ``perception="exact"``, where there is no calibration to cancel and the hands
    would only add the encoders' error. ``ValueError`` if ``obs`` lacks E, C or the task
    state."""
    check(obs)
    if env.obs_config.perception == "exact":
        return np.array(obs["task_state"], dtype=np.float64)
    return env.task.perceived(obs)


def observed(
    env: EC2CEnv,
    obs: dict[str, Any],
    first_state: np.ndarray,
    kept: dict[str, np.ndarray] | None = None,
) -> Observed:
    """The belief input of ``obs`` (:class:`~ec2c_gym.tasks.observed.Observed`, ``ValueError``
    if it lacks E, C or the task state), its task state :func:`perceived`; ``first_state`` is
    the reset observation's, perceived likewise; ``kept`` the episode's memory of earlier
    frames (:attr:`~ec2c_gym.tasks.observed.Observed.kept`; None: none kept)."""
    seen = Observed.of(obs, first_state, kept)
    return dataclasses.replace(seen, task_state=perceived(env, obs))


def observed_info(seen: Observed, task: Task, n_arms: int) -> dict[str, Any]:
    """The latest C, E and C - E of ``seen``, and the felt ``tcp_wrench`` where the task has a
    force law (force along z only: the law is fitted on the vertical offset)."""
    info: dict[str, Any] = {
        "command": seen.command[-1].copy(),
        "execution": seen.execution[-1].copy(),
        "mismatch": np.concatenate([seen.mismatch(a) for a in range(n_arms)]),
    }
    if task.force_law is not None:
        wrench = np.zeros(WRENCH_DIM * n_arms)
        for a in range(n_arms):
            wrench[WRENCH_DIM * a + 2] = felt_force(seen, task.force_law, a)
        info["tcp_wrench"] = wrench
    return info


def believe_state(env: EC2CEnv, plan_env: EC2CEnv, seen: Observed) -> None:
    """Bring ``plan_env`` (a fork of ``env``) to ``env``'s tick as ``seen`` shows it.

    The robot is ``env``'s own (joints, servo and command delay: what E and C measure to the
    encoders' precision); the objects, fixtures and record are the task's beliefs; the
    per-episode hidden settings are the env's nominal ones (its controller; masses from the
    believed record) but those the observer has felt (:meth:`Task.believed_hidden`); the plan
    perceives its own world exactly (no noise added to beliefs).
    """
    plan_env.set_state(env.get_state())
    record = env.task.new_record()
    env.task.believe(plan_env.model, plan_env.data, record, seen)
    state = plan_env.get_state()
    plan_env.set_state(
        dataclasses.replace(
            state,
            record=record,
            controller=env.controller,
            hidden=env.scene.hidden.draw_of(env.task.believed_hidden(seen)),
            noise=np.zeros_like(state.noise),
        )
    )


__all__ = ["BeliefView", "believe_state", "observed", "observed_info", "perceived"]
