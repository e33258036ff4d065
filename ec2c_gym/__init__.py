"""ec2c-gym: Gymnasium environments with the command-execution gap of a low-cost arm.

Importing the package registers the environment ids (``gym.make("EC2C-PlugBlind-v8")``); the
ids, their env classes, scripted operators and dataset task texts are :data:`REGISTRY`.
"""

from __future__ import annotations

import os

# Headless rendering by default; a user's own choice (osmesa, glfw) wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from ec2c_gym.envs import EC2CEnv, EC2CVectorEnv
from ec2c_gym.envs.registry import REGISTRY, EnvEntry, register_all
from ec2c_gym.robot.config import (
    CONTROL_DT_S,
    PHYSICS_DT_S,
    ControllerConfig,
    ObservationConfig,
)
from ec2c_gym.tasks.conveyor import ConveyorSortEnv
from ec2c_gym.tasks.microwave import MicrowaveEnv
from ec2c_gym.tasks.plug import PlugBlindEnv, PlugClearEnv, PlugEnv
from ec2c_gym.tasks.toss import TossEnv
from ec2c_gym.tasks.wipe import WipeEnv

__version__ = "0.1.0"

register_all()

__all__ = [
    "CONTROL_DT_S",
    "PHYSICS_DT_S",
    "REGISTRY",
    "ControllerConfig",
    "ConveyorSortEnv",
    "EC2CEnv",
    "EC2CVectorEnv",
    "EnvEntry",
    "MicrowaveEnv",
    "ObservationConfig",
    "PlugBlindEnv",
    "PlugClearEnv",
    "PlugEnv",
    "TossEnv",
    "WipeEnv",
    "__version__",
]
