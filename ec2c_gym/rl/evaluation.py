"""Held-out evaluation of an SB3 policy: success and stage rates as the paper scores them.

:class:`StageEvaluator` owns an evaluation ``VecEnv`` (:func:`~ec2c_gym.rl.sb3.make_vec_env`
with the training run's settings) and runs exactly ``episodes`` episodes, split evenly over
its environments, with deterministic actions. Environment ``i``'s first episode has seed
``seed_start + i`` (default 1,000,000, disjoint from the training seeds, which start at
``10,000 * seed``), and the evaluation is re-seeded every time, so successive evaluations
during training score the same episodes. A stage counts once it has been reached during an
episode; rates come with Wilson 95 % intervals.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ec2c_gym.policies.evaluate import EVAL_SEED_START, wilson


@dataclass(frozen=True)
class StageRates:
    """One evaluation's outcome."""

    episodes: int
    successes: int
    stages: dict[str, int]
    mean_return: float
    mean_length: float

    def row(self) -> dict[str, float]:
        """Flat columns for ``eval.csv`` and the SB3 logger (rates in 0..1)."""
        lo, hi = wilson(self.successes, self.episodes)
        row = {
            "success_rate": self.successes / self.episodes,
            "success_low": lo,
            "success_high": hi,
        }
        for name, count in self.stages.items():
            row[f"{name}_rate"] = count / self.episodes
        row["mean_return"] = self.mean_return
        row["mean_length"] = self.mean_length
        return row


class StageEvaluator:
    """Runs held-out episodes of a model on its own vector env (see the module docstring)."""

    def __init__(
        self,
        make_env: Any,
        episodes: int,
        *,
        seed_start: int = EVAL_SEED_START,
        max_envs: int = 10,
    ) -> None:
        self.episodes = int(episodes)
        n = max(1, min(self.episodes, max_envs))
        self.venv = make_env(n)
        self.quota = np.full(n, self.episodes // n)
        self.quota[: self.episodes % n] += 1
        self.seed_start = int(seed_start)

    def __call__(self, model: Any, normalizer: Any = None) -> StageRates:
        """Evaluate ``model`` (observations through ``normalizer``'s statistics, if any)."""
        venv = self.venv
        venv.seed(self.seed_start)
        obs = venv.reset()
        left = self.quota.copy()
        successes, returns, lengths = 0, [], []
        stages: dict[str, int] = {}
        while left.any():
            seen = obs if normalizer is None else normalizer.normalize_obs(obs)
            actions, _ = model.predict(seen, deterministic=True)
            obs, _, dones, infos = venv.step(actions)
            for i in np.flatnonzero(dones & (left > 0)).tolist():
                left[i] -= 1
                info = infos[i]
                successes += bool(info["is_success"])
                for name, reached in info["episode_stages"].items():
                    stages[name] = stages.get(name, 0) + bool(reached)
                returns.append(float(info["episode"]["r"]))
                lengths.append(int(info["episode"]["l"]))
        return StageRates(
            self.episodes, successes, stages, float(np.mean(returns)), float(np.mean(lengths))
        )

    def close(self) -> None:
        self.venv.close()


__all__ = ["StageEvaluator", "StageRates"]
