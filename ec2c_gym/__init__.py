"""ec2c-gym: Gymnasium environments with the command-execution gap of a low-cost arm.

Importing the package registers the environment ids (``gym.make("EC2C-PlugBlind-v4")``).
"""

from __future__ import annotations

import os

# Headless rendering by default; a user's own choice (osmesa, glfw) wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from gymnasium.envs.registration import register

from ec2c_gym.config import (
    CONTROL_DT_S,
    PHYSICS_DT_S,
    ControllerConfig,
    ObservationConfig,
)
from ec2c_gym.envs import (
    ConveyorSortEnv,
    EC2CEnv,
    MicrowaveEnv,
    PlugBlindEnv,
    PlugClearEnv,
    PlugEnv,
    TossEnv,
    WipeEnv,
)
from ec2c_gym.vector import EC2CVectorEnv, vector_entry_point

__version__ = "0.1.0"

#: Registered ids and their env classes (each task's ``episode_s`` sets the time limit).
ENV_SPECS: dict[str, type[EC2CEnv]] = {
    "EC2C-PlugClear-v4": PlugClearEnv,
    "EC2C-PlugBlind-v4": PlugBlindEnv,
    "EC2C-ConveyorSort-v4": ConveyorSortEnv,
    "EC2C-Wipe-v4": WipeEnv,
    "EC2C-Toss-v4": TossEnv,
    "EC2C-Microwave-v4": MicrowaveEnv,
}

for _env_id, _cls in ENV_SPECS.items():
    register(
        id=_env_id,
        entry_point=f"{_cls.__module__}:{_cls.__name__}",
        max_episode_steps=round(_cls.task_class.episode_s / CONTROL_DT_S),
        vector_entry_point=vector_entry_point(_cls),
    )

__all__ = [
    "CONTROL_DT_S",
    "ENV_SPECS",
    "PHYSICS_DT_S",
    "ControllerConfig",
    "ConveyorSortEnv",
    "EC2CEnv",
    "EC2CVectorEnv",
    "MicrowaveEnv",
    "ObservationConfig",
    "PlugBlindEnv",
    "PlugClearEnv",
    "PlugEnv",
    "TossEnv",
    "WipeEnv",
    "__version__",
]
