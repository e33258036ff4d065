"""The arm: its constants (names, dimensions, limits), its configuration and its servo stack;
the argument checks every layer uses.

The lowest layer of the package: it imports nothing of the project but the compiled core.
"""

from ec2c_gym.robot.arm import Arm
from ec2c_gym.robot.checks import check_int, check_number
from ec2c_gym.robot.config import (
    CONTROL_DT_S,
    OBS_MODES,
    PHYSICS_DT_S,
    ControllerConfig,
    ObservationConfig,
)

__all__ = [
    "CONTROL_DT_S",
    "OBS_MODES",
    "PHYSICS_DT_S",
    "Arm",
    "ControllerConfig",
    "ObservationConfig",
    "check_int",
    "check_number",
]
