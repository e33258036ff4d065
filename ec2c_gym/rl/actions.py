"""Action interfaces for learning: an env acting through a command mapping.

The env's action stays the absolute command C; :class:`RelativeCommand`,
:class:`NormalizedCommand` and :class:`VectorCommandWrapper` put the mappings of
:mod:`ec2c_gym.robot.commands` (:class:`RelativeMapping`: a move of the last command;
:class:`NormalizedMapping`: an absolute command in a box; re-exported here) on an env, taking
the last command from each step's info.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, SupportsFloat, cast

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space

from ec2c_gym.robot.commands import GRIPPER_MODES, Mapping, NormalizedMapping, RelativeMapping

if TYPE_CHECKING:
    from ec2c_gym.envs.base import EC2CEnv


def _env_arms(env: gym.Env) -> int:
    """The arm count of the EC2C env under ``env``'s wrappers."""
    return cast("EC2CEnv", env.unwrapped).n_arms


class CommandWrapper(gym.ActionWrapper):
    """A single env acting through ``mapping`` (:class:`RelativeMapping` or
    :class:`NormalizedMapping`); the last command is taken from each step's info."""

    def __init__(self, env: gym.Env, mapping: Mapping) -> None:
        super().__init__(env)
        if mapping.n_arms != _env_arms(env):
            raise ValueError(f"mapping is for {mapping.n_arms} arms, the env has {_env_arms(env)}")
        self.mapping = mapping
        self.action_space = mapping.space
        self._last: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._last = np.array(info["command"])
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(self.action(action))
        self._last = np.array(info["command"])
        return obs, reward, terminated, truncated, info

    def action(self, action: Any) -> np.ndarray:
        if self._last is None:
            raise RuntimeError("call reset() before step()")
        return self.mapping.command(action, self._last)


class VectorCommandWrapper(gym.vector.VectorActionWrapper):
    """A vector env (e.g. :class:`~ec2c_gym.envs.vector.EC2CVectorEnv`) acting through ``mapping``:
    one batched call for all N actions, the last commands taken from each step's info (an
    autoreset environment's row holds its reset command)."""

    def __init__(self, env: gym.vector.VectorEnv, mapping: Mapping) -> None:
        super().__init__(env)
        self.mapping = mapping
        self.single_action_space = mapping.space
        self.action_space = batch_space(mapping.space, env.num_envs)
        self._last: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._last = np.array(info["command"])
        return obs, info

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        obs, rewards, terminated, truncated, info = self.env.step(self.actions(actions))
        self._last = np.array(info["command"])
        return obs, rewards, terminated, truncated, info

    def actions(self, actions: Any) -> np.ndarray:
        if self._last is None:
            raise RuntimeError("call reset() before step()")
        return self.mapping.command(actions, self._last)


class RelativeCommand(CommandWrapper):
    """``env`` acting through a :class:`RelativeMapping` (keyword arguments: its fields)."""

    def __init__(self, env: gym.Env, **kwargs: Any) -> None:
        super().__init__(env, RelativeMapping(n_arms=_env_arms(env), **kwargs))


class NormalizedCommand(CommandWrapper):
    """``env`` acting through a :class:`NormalizedMapping` (keyword arguments: its fields)."""

    def __init__(self, env: gym.Env, **kwargs: Any) -> None:
        super().__init__(env, NormalizedMapping(n_arms=_env_arms(env), **kwargs))


__all__ = [
    "GRIPPER_MODES",
    "CommandWrapper",
    "NormalizedCommand",
    "NormalizedMapping",
    "RelativeCommand",
    "RelativeMapping",
    "VectorCommandWrapper",
]
