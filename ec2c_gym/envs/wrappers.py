"""Wrappers of a single env. :class:`StageStart`, for stage-wise evaluation: episodes that
start where the task's scripted operator begins a given stage.

The paper scores the Microwave's stages independently (a policy can fail to open the door and
still place the object when started from an open door). :class:`StageStart` wraps an env so that
``reset(seed=s)`` returns the state the task's scripted operator reaches, from the seeded reset,
at the start of ``stage``: the first tick at which every earlier stage has been reached (for
the first stage, the reset itself). It is seeded and deterministic: the same seed gives the same
start, bit for bit.

The operator drives the unwrapped env, so wrappers (Gymnasium's ``TimeLimit``) do not count its
ticks: the policy gets the full episode from the stage's start. The task's sticky stage flags
keep the earlier stages reached; score the start stage and the later ones. Stage names are the
keys of ``info["stages"]`` in the task's order (``env.unwrapped.task.stage_names``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from ec2c_gym.envs.registry import entry


class StageStart(gym.Wrapper):
    """``reset`` starts at ``stage``, in the state the scripted operator reaches there.

    Args:
        env: a single EC2C env (``gym.make(...)``).
        stage: the stage to start at (a key of ``info["stages"]``).
        max_ticks: the operator's budget to reach it (default: the env's episode length).

    Raises:
        ValueError: an unknown stage. ``reset`` raises ``RuntimeError`` if the operator does
            not reach the stage in ``max_ticks`` for that seed.
    """

    def __init__(self, env: gym.Env, stage: str, max_ticks: int | None = None) -> None:
        super().__init__(env)
        names = list(env.unwrapped.task.stage_names)  # type: ignore[attr-defined]
        if stage not in names:
            raise ValueError(f"stage must be one of {names}, got {stage!r}")
        self.stage = stage
        self.before = names[: names.index(stage)]
        self.max_ticks = max_ticks or env.unwrapped.episode_steps  # type: ignore[attr-defined]
        if env.spec is None:
            raise ValueError("StageStart needs a registered env (gym.make) to find its operator")
        self._env_id = env.spec.id

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        if not self.before:
            return obs, info
        base = self.env.unwrapped
        # Resolved from the registry's entry point: the operators sit above the envs.
        operator = entry(self._env_id).operator_class()()
        operator.reset(base, obs, info)
        for _ in range(self.max_ticks):
            if all(info["stages"][s] for s in self.before):
                return obs, info
            obs, _, terminated, truncated, info = base.step(operator(obs, info))
            if terminated or truncated:
                break
        raise RuntimeError(
            f"{self._env_id} seed {seed}: the operator did not reach the start of stage "
            f"{self.stage!r} (stages {info['stages']})"
        )


__all__ = ["StageStart"]
