"""ec2c-gym: Gymnasium environments with the command-execution gap of a low-cost arm.

Importing the package registers the environment ids (``gym.make("EC2C-PlugBlind-v0")``).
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

__version__ = "0.1.0"

#: Registered ids with their entry points and episode length in seconds.
ENV_SPECS: dict[str, tuple[str, float]] = {
    "EC2C-PlugClear-v0": ("ec2c_gym.envs.plug:PlugClearEnv", 15.0),
    "EC2C-PlugBlind-v0": ("ec2c_gym.envs.plug:PlugBlindEnv", 15.0),
    "EC2C-ConveyorSort-v0": ("ec2c_gym.envs.conveyor:ConveyorSortEnv", 10.0),
    "EC2C-Wipe-v0": ("ec2c_gym.envs.wipe:WipeEnv", 25.0),
    "EC2C-Toss-v0": ("ec2c_gym.envs.toss:TossEnv", 10.0),
    "EC2C-Microwave-v0": ("ec2c_gym.envs.microwave:MicrowaveEnv", 30.0),
}

for _env_id, (_entry, _seconds) in ENV_SPECS.items():
    register(
        id=_env_id,
        entry_point=_entry,
        max_episode_steps=round(_seconds / CONTROL_DT_S),
    )

__all__ = [
    "CONTROL_DT_S",
    "ENV_SPECS",
    "PHYSICS_DT_S",
    "ControllerConfig",
    "ConveyorSortEnv",
    "EC2CEnv",
    "MicrowaveEnv",
    "ObservationConfig",
    "PlugBlindEnv",
    "PlugClearEnv",
    "PlugEnv",
    "TossEnv",
    "WipeEnv",
    "__version__",
]
