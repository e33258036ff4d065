"""An env's state: the snapshot get_state returns, and copies of observations and infos."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ec2c_gym import _core
from ec2c_gym.robot.config import ControllerConfig
from ec2c_gym.tasks.base import TaskRecord
from ec2c_gym.tasks.hidden import HiddenDraw

#: What ``get_state`` saves of the MjData: everything that ``mj_step`` reads.
PHYSICS_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass
class EnvState:
    """A snapshot of an env (see :meth:`EC2CEnv.get_state`); treat it as opaque."""

    physics: np.ndarray
    record: TaskRecord | None
    stack: _core.ArmStack
    controller: ControllerConfig
    #: The episode's hidden contact parameters (None: nominal).
    hidden: HiddenDraw | None
    #: The observation cameras' remount (None: as modelled; :mod:`ec2c_gym.envs.visual`).
    remount: np.ndarray | None
    #: The episode's jitter table (ticks, task-state entries).
    noise: np.ndarray
    #: The episode's camera calibration errors (cameras, 6).
    calibration: np.ndarray
    encoder_noise: np.ndarray
    tick: int
    rng_state: Mapping[str, Any]
    needs_reset: bool
    last: tuple[dict[str, Any], dict[str, Any]] | None


def copy_tree(value: Any) -> Any:
    """Copies of the arrays in nested dicts and tuples (observations, infos)."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, dict):
        return {k: copy_tree(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return tuple(copy_tree(v) for v in value)
    return value
