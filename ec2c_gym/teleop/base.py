"""Scripted teleoperators: privileged experts that compensate for the servo like a human.

An operator is a callable ``operator(obs, info) -> action`` that is reset with the env it
drives. It may read the simulator directly (``env.unwrapped.data``): it stands in for a human
with a side view, who knows where things really are. :func:`rollout` runs one episode and
records what a dataset needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np


class ScriptedOperator:
    """Base class of the task operators."""

    def reset(self, env: gym.Env, obs: dict[str, Any], info: dict[str, Any]) -> None:
        raise NotImplementedError

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        raise NotImplementedError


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

    ``policy.reset(env, obs, info)`` is called first if it exists. ``on_step(env, obs, info)``
    is called after every step (e.g. to grab video frames). Stage flags are accumulated: a
    stage counts once it has been reached during the episode.
    """
    obs, info = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset(env, obs, info)
    ep = Episode(seed=seed, initial_execution=info["execution"])
    reached = dict(info["stages"])
    while True:
        action = policy(obs, info)
        obs, _, terminated, truncated, info = env.step(action)
        ep.steps += 1
        for k, v in info["stages"].items():
            reached[k] = reached.get(k, False) or v
        if record:
            ep.actions.append(np.asarray(action, dtype=np.float64).copy())
            ep.commands.append(info["command"])
            ep.executions.append(info["execution"])
            ep.mismatches.append(info["mismatch"])
            ep.wrenches.append(info["tcp_wrench"])
        if on_step is not None:
            on_step(env, obs, info)
        if info["is_success"]:
            ep.success = True
        if terminated or truncated:
            ep.unstable = bool(info["physics_unstable"])
            break
    ep.stages = reached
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
