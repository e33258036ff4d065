"""Task environments, one module per task on the shared :class:`EC2CEnv` base."""

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.conveyor import ConveyorSortEnv
from ec2c_gym.envs.microwave import MicrowaveEnv
from ec2c_gym.envs.plug import PlugBlindEnv, PlugClearEnv, PlugEnv
from ec2c_gym.envs.toss import TossEnv
from ec2c_gym.envs.wipe import WipeEnv

__all__ = [
    "ConveyorSortEnv",
    "EC2CEnv",
    "MicrowaveEnv",
    "PlugBlindEnv",
    "PlugClearEnv",
    "PlugEnv",
    "TossEnv",
    "WipeEnv",
]
