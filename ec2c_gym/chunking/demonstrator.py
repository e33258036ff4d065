"""The observation-only expert as a recording's demonstrator: :class:`ExpertDemonstrator`.

The expert is the one DAgger labels with and the ceilings' observed chunked planner measures
(:func:`~ec2c_gym.chunking.planner.observation_only_expert`): the task's scripted operator
reading only what a policy observes, planning each chunk on a fork of the env brought to the
state the observation implies. As a demonstrator it drives the episode through the paper's
chunking (30 model steps planned, 15 executed, 3 control ticks a model step) in sync at zero
latency, so that no frame holds a pause for an inference; a recording's frames then hold the
commands it executes, as they hold a scripted operator's. It is an operator as
:func:`~ec2c_gym.envs.episode.run_episode` drives one (``reset(env, obs, info)``, then
``(obs, info) -> command``) with the metadata a recording asks of one, and no human model:
the expert is a planner, not a person. The env must observe E, C and the task state
(``obs_mode="EC"``, ``task_state=True``), as the recorder's does. ``ec2c-gym record --expert``
records with it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ec2c_gym.chunking.planner import (
    PAPER_EXEC_HORIZON,
    PAPER_HORIZON,
    PAPER_INTERP,
    observation_only_expert,
)
from ec2c_gym.chunking.runner import ChunkRunner
from ec2c_gym.operators.lookup import make_operator


class ExpertDemonstrator:
    """The observation-only expert of ``env_id``, executing its chunks (see the module
    docstring)."""

    def __init__(self, env_id: str) -> None:
        self.env_id = env_id
        self.name = f"expert: ObservationOnly({make_operator(env_id).name}) on ObservedStart"
        self.planner = observation_only_expert(env_id, PAPER_HORIZON, PAPER_INTERP, "sync")
        self._runner: ChunkRunner | None = None
        self._trace: Any = None

    def reset(self, env: Any, obs: dict[str, Any], info: dict[str, Any]) -> None:
        if self._runner is None or self._runner.env is not env:
            self._runner = ChunkRunner(
                env,
                self.planner,
                mode="sync",
                horizon=PAPER_HORIZON,
                exec_horizon=PAPER_EXEC_HORIZON,
                interp=PAPER_INTERP,
                latency=0.0,
            )
            self.planner.exec_horizon = self._runner.executor.exec_horizon
        seed = env.unwrapped.np_random_seed
        self._trace = self._runner.start_episode(int(seed), env, obs, info)

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        if self._runner is None:
            raise RuntimeError("reset the demonstrator before it acts")
        return self._runner.act(obs, info["command"], self._trace)

    def settings(self) -> dict[str, Any]:
        """What the recording's metadata names of how the expert ran."""
        return {
            "planner": "ObservationOnly on ObservedStart",
            "horizon": PAPER_HORIZON,
            "exec_horizon": PAPER_EXEC_HORIZON,
            "interp": PAPER_INTERP,
            "mode": "sync",
            "latency_s": 0.0,
        }

    def episode_stats(self) -> dict[str, Any]:
        """The episode's inferences (plans made)."""
        return {"inferences": 0 if self._runner is None else self._runner.executor.n_inferences}

    def episode_params(self) -> None:
        """No human model."""
        return None


__all__ = ["ExpertDemonstrator"]
