"""What one observation shows of a task: the input of a task's belief hook.

:class:`Observed` holds the latest task state (the camera's estimate, with whatever noise the
env's perception draws; the observation-only views hand it over as the observer perceives it,
:func:`ec2c_gym.envs.beliefs.perceived`), the first one of the episode, and the proprioceptive
windows E and C (``obs["execution"]``, ``obs["command"]``: T_obs rows, 7 per arm). A task's
:meth:`~ec2c_gym.tasks.base.Task.believe` writes what these imply into a scratch ``MjData`` and
record, so that the task's accessors read beliefs (:class:`ec2c_gym.envs.beliefs.BeliefView`).
:func:`felt_force` is the force the servo's offset implies: the mismatch C - E along z through
a spring law fitted per task, the only force an observation holds (no policy sees the wrench).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Observed:
    """One observation as a belief hook reads it (see the module docstring)."""

    #: The latest task state (``obs["task_state"]``).
    task_state: np.ndarray
    #: The task state of the episode's first observation (what stood where at the reset).
    first_state: np.ndarray
    #: The execution window E (T_obs, 7 per arm) and the command window C.
    execution: np.ndarray
    command: np.ndarray
    #: What the observer keeps from this episode's earlier frames: one dict per episode, shared
    #: by every frame's ``Observed``; a belief hook may read and update it (PlugBlind keeps the
    #: last hole estimate seen clear of the occlusion).
    kept: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def of(
        cls,
        obs: dict[str, Any],
        first_state: np.ndarray,
        kept: dict[str, np.ndarray] | None = None,
    ) -> Observed:
        """The belief input of an observation (``ValueError`` if it lacks E, C or the task
        state: the observation-only operators need the EC observation with the task state);
        ``kept``: the episode's memory (None: a fresh one)."""
        check(obs)
        return cls(
            np.asarray(obs["task_state"], dtype=np.float64),
            np.asarray(first_state, dtype=np.float64),
            np.asarray(obs["execution"], dtype=np.float64),
            np.asarray(obs["command"], dtype=np.float64),
            {} if kept is None else kept,
        )

    def mismatch(self, arm: int = 0) -> np.ndarray:
        """The latest mismatch C - E of one arm (7: position, angles, width; angles wrapped)."""
        d = self.command[-1, 7 * arm : 7 * arm + 7] - self.execution[-1, 7 * arm : 7 * arm + 7]
        d[3:6] = (d[3:6] + np.pi) % (2 * np.pi) - np.pi
        return d


def check(obs: dict[str, Any]) -> None:
    """``ValueError`` unless ``obs`` holds what an observer reads: E, C and the task state."""
    missing = [k for k in ("task_state", "execution", "command") if k not in obs]
    if missing:
        raise ValueError(
            f"an observation-only view needs obs keys {missing} (obs_mode 'EC', task_state)"
        )


def pose(state: np.ndarray) -> np.ndarray:
    """An estimated free-body pose (position 3, quaternion 4) with its quaternion made unit
    (the camera's noise leaves it a little off the sphere)."""
    out = np.asarray(state[:7], dtype=np.float64).copy()
    out[3:] /= np.linalg.norm(out[3:])
    return out


def felt_force(seen: Observed, law: tuple[float, float], arm: int = 0) -> float:
    """The vertical contact force (N, up on the tool) that the servo's offset implies:
    ``law[0] * (E_z - C_z) + law[1]``, clipped at 0 (a contact only pushes)."""
    return max(0.0, law[0] * -float(seen.mismatch(arm)[2]) + law[1])


__all__ = ["Observed", "check", "felt_force", "pose"]
