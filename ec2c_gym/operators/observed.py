"""The observation-only operator: a scripted operator reading only what a policy's observation
holds.

:class:`ObservationOnly` wraps any :class:`~ec2c_gym.operators.base.ScriptedOperator` (a bare one
or a :class:`~ec2c_gym.operators.human.HumanOperator`) and hands it a
:class:`~ec2c_gym.envs.beliefs.BeliefView` instead of the env's privileged view: before every
call the view is rewritten from the observation, and the operator gets the view's ``info`` (C,
E, their mismatch, a felt force) instead of the env's. The operator's code is the same; what it
can no longer know is listed in ``docs/operators.md`` ("The observation-only view").
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.beliefs import BeliefView
from ec2c_gym.operators.base import ScriptedOperator
from ec2c_gym.tasks.view import TaskView


class ObservationOnly(ScriptedOperator):
    """``inner`` reading the episode through its observations (see the module docstring).

    Reset it with an env or a wrapper (a belief view is made of an env, not of another view).
    The observation must hold E, C and the task state (obs_mode ``"EC"``, ``task_state=True``).
    """

    def __init__(self, inner: ScriptedOperator) -> None:
        if not isinstance(inner, ScriptedOperator):
            raise TypeError(f"inner must be a ScriptedOperator, got {type(inner).__name__}")
        self.inner = inner

    def reset(self, env: gym.Env | TaskView, obs: dict[str, Any], info: dict[str, Any]) -> None:
        if not isinstance(env, gym.Env):
            raise TypeError("ObservationOnly is reset with an env, not a task view")
        self.view = self.beliefs = BeliefView(env)
        # The memory of earlier frames is the operator's own: a copy (a plan's snapshot) keeps
        # what it had seen, while the view is shared.
        self.kept: dict[str, np.ndarray] = {}
        self.beliefs.observe(obs, first=True, kept=self.kept)
        self.inner.reset(self.beliefs, obs, self.beliefs.info)

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        self.beliefs.observe(obs, kept=self.kept)
        return self.inner(obs, self.beliefs.info)

    @property
    def ballistic(self) -> bool:
        return self.inner.ballistic

    def apply_variation(self, variation: Any) -> None:
        self.inner.apply_variation(variation)

    def episode_stats(self) -> dict[str, Any]:
        return self.inner.episode_stats()

    @property
    def name(self) -> str:
        return self.inner.name

    def settings(self) -> dict[str, Any]:
        return self.inner.settings()

    def episode_params(self) -> dict[str, Any] | None:
        return self.inner.episode_params()

    def shared(self) -> dict[int, Any]:
        """A copy shares the belief view (its scratch state is rewritten before every read)."""
        view = self.__dict__.get("view")
        memo = self.inner.shared()
        return memo if view is None else {**memo, id(view): view}

    def set_command(self, command: np.ndarray) -> None:
        self.inner.set_command(command)

    def tell_pause(self, ticks: int | None, period: int | None = None) -> None:
        super().tell_pause(ticks, period)
        self.inner.tell_pause(ticks, period)


__all__ = ["ObservationOnly"]
