"""Command mappings: a normalised action in ``[-1, 1]^(7 n_arms)`` as the absolute command C.

For one action ``(7 n,)`` or a batch ``(N, 7 n)``:

* :class:`RelativeMapping`, per arm ``[dx, dy, dz, rx, ry, rz, g]``: the last command
  (``info["command"]``) moved by ``a[:3] * max_translation_m`` in the base frame and turned by
  the rotation vector ``a[3:6] * max_rotation_rad`` in the tool frame, clipped to the workspace;
  the gripper (:data:`GRIPPER_MODES`) ``absolute`` (-1..1 is 0..88 mm) or ``delta``.
* :class:`NormalizedMapping`: the absolute command, ``[-1, 1]`` mapped linearly onto the
  workspace's position and gripper ranges, ``+- max_tilt_rad`` of roll and pitch about pointing
  down and ``+- max_yaw_rad`` of yaw.

Out-of-range actions are clipped to ``[-1, 1]``, NaN or inf raise ``ValueError``. The RL
wrappers (:mod:`ec2c_gym.rl.actions`) and the live teleoperation (:mod:`ec2c_gym.teleop.live`)
act through them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from gymnasium import spaces

from ec2c_gym import _core
from ec2c_gym.robot.checks import check_int, check_positive
from ec2c_gym.robot.constants import GRIPPER_MAX_WIDTH_M, WORKSPACE_HIGH, WORKSPACE_LOW

#: ``gripper`` modes of :class:`RelativeMapping`.
GRIPPER_MODES = ("absolute", "delta")


def _unit_actions(action: Any, dim: int) -> np.ndarray:
    """``action`` as float64 clipped to [-1, 1], or ValueError naming the problem."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape[-1:] != (dim,) or a.ndim > 2:
        raise ValueError(f"action must have shape ({dim},) or (N, {dim}), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError("action contains NaN or inf")
    return np.clip(a, -1.0, 1.0)


@dataclass(frozen=True)
class _UnitMapping:
    """What both mappings share: ``n_arms`` arms, a float32 action in [-1, 1] per component."""

    n_arms: int = 1

    @property
    def space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (7 * self.n_arms,), dtype=np.float32)


@dataclass(frozen=True)
class RelativeMapping(_UnitMapping):
    """A normalised action as a move of the last command (see the module docstring)."""

    max_translation_m: float = 0.005
    max_rotation_rad: float = 0.03
    gripper: str = "absolute"
    max_gripper_m: float = 0.002

    def __post_init__(self) -> None:
        check_int("n_arms", self.n_arms, 1, 2)
        check_positive("max_translation_m", self.max_translation_m, 0.05)
        check_positive("max_rotation_rad", self.max_rotation_rad, 0.5)
        check_positive("max_gripper_m", self.max_gripper_m, GRIPPER_MAX_WIDTH_M)
        if self.gripper not in GRIPPER_MODES:
            raise ValueError(f"gripper must be one of {GRIPPER_MODES}, got {self.gripper!r}")

    @cached_property
    def _unit(self) -> np.ndarray:
        """The delta of action 1 per component (the gripper's in ``delta`` mode)."""
        t, r, g = self.max_translation_m, self.max_rotation_rad, self.max_gripper_m
        return _tiled((t, t, t, r, r, r, g), self.n_arms)

    @cached_property
    def _workspace(self) -> tuple[np.ndarray, np.ndarray]:
        return _tiled(WORKSPACE_LOW, self.n_arms), _tiled(WORKSPACE_HIGH, self.n_arms)

    @cached_property
    def _scale(self) -> np.ndarray:
        """The delta per unit of action: :attr:`_unit`, the gripper's 0 in ``absolute`` mode."""
        scale = self._unit.copy()
        if self.gripper == "absolute":
            scale[6::7] = 0.0
        return scale

    def command(self, action: Any, last_command: np.ndarray) -> np.ndarray:
        """The absolute command(s) for ``action`` from ``last_command`` (same leading shape)."""
        a = _unit_actions(action, 7 * self.n_arms)
        cmd = _core.apply_pose_delta(np.broadcast_to(last_command, a.shape), a * self._scale)
        if self.gripper == "absolute":
            cmd[..., 6::7] = 0.5 * (a[..., 6::7] + 1.0) * GRIPPER_MAX_WIDTH_M
        return np.clip(cmd, *self._workspace)

    def action_for(self, command: np.ndarray, last_command: np.ndarray) -> np.ndarray:
        """The action (float32, clipped to [-1, 1]) that moves ``last_command`` towards
        ``command`` (same shape): the inverse of :meth:`command` where the move fits in one
        tick (``_core.pose_delta``). Used to put an operator's demonstrations into an RL replay
        buffer."""
        c = np.asarray(command, dtype=np.float64)
        a = _core.pose_delta(np.asarray(last_command, dtype=np.float64), c) / self._unit
        if self.gripper == "absolute":
            a[..., 6::7] = 2.0 * c[..., 6::7] / GRIPPER_MAX_WIDTH_M - 1.0
        return np.clip(a, -1.0, 1.0).astype(np.float32)


@dataclass(frozen=True)
class NormalizedMapping(_UnitMapping):
    """A normalised action as an absolute command in a box (see the module docstring)."""

    max_tilt_rad: float = 0.5
    max_yaw_rad: float = 1.5

    def __post_init__(self) -> None:
        check_int("n_arms", self.n_arms, 1, 2)
        check_positive("max_tilt_rad", self.max_tilt_rad, math.pi / 2)
        check_positive("max_yaw_rad", self.max_yaw_rad, math.pi)

    @cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The commands of actions -1 and +1, per component."""
        low, high = np.array(WORKSPACE_LOW), np.array(WORKSPACE_HIGH)
        tilt, yaw = self.max_tilt_rad, self.max_yaw_rad
        low[3:6], high[3:6] = (-tilt, -tilt, -yaw), (tilt, tilt, yaw)
        return _tiled(low, self.n_arms), _tiled(high, self.n_arms)

    def command(self, action: Any, last_command: np.ndarray | None = None) -> np.ndarray:
        """The absolute command(s) for ``action`` (``last_command`` is not used)."""
        a = _unit_actions(action, 7 * self.n_arms)
        low, high = self.bounds
        return low + 0.5 * (a + 1.0) * (high - low)


def _tiled(row: Any, n_arms: int) -> np.ndarray:
    return np.tile(np.asarray(row, dtype=np.float64), n_arms)


Mapping = RelativeMapping | NormalizedMapping

__all__ = ["GRIPPER_MODES", "Mapping", "NormalizedMapping", "RelativeMapping"]
