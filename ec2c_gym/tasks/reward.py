"""The reward: a task's terms weighed once, the same way by both drivers.

A task's :meth:`~ec2c_gym.tasks.base.Task.evaluate` returns its reward terms unweighted, in the
order of its :attr:`~ec2c_gym.tasks.base.Task.reward_weights` (the defaults). A :class:`Reward`
holds the weights an env was made with:

* ``reward_weights``: a dict overriding some of the defaults (unknown terms raise);
* ``sparse_reward=True``: the success term alone, weight 1 (every other weight 0), the reward
  an RL user asks for when shaping is unwanted.

Per step the env's reward is ``sum(w_k * t_k)``, and ``info["reward_<term>"]`` holds each
weighted ``w_k * t_k`` (Gymnasium's MuJoCo v5 convention), so the terms sum to the reward. The
compiled task hooks weigh them in the call that evaluates them (``TaskHooks.tick`` takes
:attr:`Reward.weights`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ec2c_gym.robot.checks import check_number

#: The term every task has: 1 on a tick where the task is solved.
SUCCESS_TERM = "success"


@dataclass(frozen=True)
class Reward:
    """Weights of a task's reward terms (see the module docstring)."""

    names: tuple[str, ...]
    weights: tuple[float, ...]

    @classmethod
    def for_task(
        cls, defaults: dict[str, float], weights: dict[str, Any] | None, sparse: bool
    ) -> Reward:
        """The weights of a task whose defaults are ``defaults``.

        Raises:
            TypeError: ``weights`` is not a dict, or a weight is not a number.
            ValueError: an unknown term, a non-finite weight, or ``weights`` with ``sparse``.
        """
        if weights is not None and not isinstance(weights, dict):
            raise TypeError(f"reward_weights must be a dict, got {type(weights).__name__}")
        if not isinstance(sparse, bool):
            raise TypeError(f"sparse_reward must be a bool, got {sparse!r}")
        weights = dict(weights or {})
        if sparse and weights:
            raise ValueError("pass reward_weights or sparse_reward=True, not both")
        unknown = sorted(set(weights) - set(defaults))
        if unknown:
            raise ValueError(f"unknown reward terms {unknown}; this task has {list(defaults)}")
        if sparse:
            values = {k: float(k == SUCCESS_TERM) for k in defaults}
        else:
            values = {
                k: check_number(f"reward_weights[{k!r}]", weights.get(k, w))
                for k, w in defaults.items()
            }
        return cls(tuple(defaults), tuple(values[k] for k in defaults))

    @property
    def info_keys(self) -> tuple[str, ...]:
        """The ``info`` keys of the weighted terms, ``reward_<term>``."""
        return tuple(f"reward_{name}" for name in self.names)


__all__ = ["SUCCESS_TERM", "Reward"]
