"""The one episode loop: operators, recording, the chunk runner and the studies all run it.

:func:`run_episode` resets the env, resets the policy (``policy.reset(env, obs, info)`` where
the policy has one), then steps ``policy(obs, info)`` until the episode terminates or
truncates. Stages are accumulated as the paper scores them: a stage counts once it has been
reached during the episode. ``on_step(obs, info, action, next_obs, next_info)`` sees every
transition (the observation and info the action was chosen from, and what followed), so each
caller records what it needs without a loop of its own.

:func:`run_rows` is its counterpart on the vector env: episodes of a sequence of seeds, each
environment running one at a time and a finished one starting the next seed
(``reset_rows``). Each running row's :class:`RowDriver` chooses its action from the batched
observation and info and sees every step; an idle row holds its command.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

#: ``on_step(obs, info, action, next_obs, next_info)``.
StepHook = Callable[[dict[str, Any], dict[str, Any], Any, dict[str, Any], dict[str, Any]], None]


@dataclass
class EpisodeOutcome:
    """How an episode went."""

    seed: int | None
    steps: int = 0
    #: Success at any tick of the episode.
    success: bool = False
    #: Each stage: reached at any tick (reset included).
    stages: dict[str, bool] = field(default_factory=dict)
    terminated: bool = False
    truncated: bool = False
    #: The episode was truncated by a physics instability.
    unstable: bool = False
    #: The info of reset (the first tick).
    first_info: dict[str, Any] = field(default_factory=dict)
    #: The info of the last step.
    last_info: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def start(cls, seed: int | None, info: dict[str, Any]) -> EpisodeOutcome:
        """An episode's outcome at its reset (``info`` is the reset's)."""
        out = cls(seed=seed, first_info=info, stages=dict(info["stages"]))
        out.success = bool(info["is_success"])
        return out

    def tick(self, info: dict[str, Any]) -> None:
        """Count one step whose info is ``info``: a stage or success reached stays reached."""
        self.steps += 1
        for k, v in info["stages"].items():
            self.stages[k] = bool(self.stages.get(k, False) or v)
        self.success = self.success or bool(info["is_success"])

    def end(self, terminated: bool, truncated: bool, info: dict[str, Any]) -> None:
        """Close the episode on its last step's flags and info."""
        self.terminated, self.truncated = bool(terminated), bool(truncated)
        self.unstable = bool(info.get("physics_unstable", False))
        self.last_info = info


def run_episode(
    env: gym.Env,
    policy: Any,
    seed: int | None,
    *,
    options: dict[str, Any] | None = None,
    on_step: StepHook | None = None,
) -> EpisodeOutcome:
    """Run one episode of ``policy`` (anything with ``(obs, info) -> action``) on ``env``."""
    obs, info = env.reset(seed=seed, options=options)
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset(env, obs, info)
    out = EpisodeOutcome.start(seed, info)
    while True:
        action = policy(obs, info)
        next_obs, _, terminated, truncated, next_info = env.step(action)
        if on_step is not None:
            on_step(obs, info, action, next_obs, next_info)
        obs, info = next_obs, next_info
        out.tick(info)
        if terminated or truncated:
            out.end(terminated, truncated, info)
            return out


class RowDriver(Protocol):
    """What drives one row's episode in :func:`run_rows` (it knows its row)."""

    def act(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        """The row's action from the batched observation and info."""
        ...

    def step(
        self, obs: dict[str, Any], info: dict[str, Any], terminated: bool, truncated: bool
    ) -> Any:
        """See the step's batched observation and info; the episode's result once it ended
        (``terminated`` or ``truncated``), else None."""
        ...


#: ``start(row, seed, obs, info)``: the driver of a row's new episode, from its reset's
#: batched observation and info.
StartRow = Callable[[int, int, dict[str, Any], dict[str, Any]], RowDriver]


#: ``before_act(obs, info, drivers)``: called each tick before the rows act, with the running
#: rows' drivers by row (a batched policy call for the rows that need one).
BeforeAct = Callable[[dict[str, Any], dict[str, Any], dict[int, Any]], None]


def run_rows(
    venv: Any, seeds: Iterable[int], start: StartRow, before_act: BeforeAct | None = None
) -> Iterator[tuple[int, Any]]:
    """Episodes of ``seeds`` on an EC2C vector env; yields ``(index of the seed, result)`` as
    each episode ends (rows end out of seed order). ``seeds`` may be endless."""
    n = venv.num_envs
    queue = enumerate(int(s) for s in seeds)
    first = dict(zip(range(n), queue, strict=False))
    running: list[tuple[int, RowDriver] | None] = [None] * n
    obs, info = venv.reset(seed=[first[i][1] if i in first else None for i in range(n)])
    for row, (k, seed) in first.items():
        running[row] = (k, start(row, seed, obs, info))
    while any(job is not None for job in running):
        actions = np.array(info["command"], dtype=np.float64)
        if before_act is not None:
            before_act(obs, info, {row: job[1] for row, job in enumerate(running) if job})
        for row, job in enumerate(running):
            if job is not None:
                actions[row] = job[1].act(obs, info)
        obs, _, terminated, truncated, info = venv.step(actions)
        restart: dict[int, tuple[int, int]] = {}
        for row, job in enumerate(running):
            if job is None:
                continue
            result = job[1].step(obs, info, bool(terminated[row]), bool(truncated[row]))
            if result is None:
                continue
            yield job[0], result
            running[row] = None
            following = next(queue, None)
            if following is not None:
                restart[row] = following
        if restart:
            obs, info = venv.reset_rows({row: seed for row, (_, seed) in restart.items()})
            for row, (k, seed) in restart.items():
                running[row] = (k, start(row, seed, obs, info))
