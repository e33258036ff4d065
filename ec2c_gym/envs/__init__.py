"""Task environments, one module per task on the shared :class:`EC2CEnv` base."""

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.plug import PlugBlindEnv, PlugClearEnv, PlugEnv

__all__ = ["EC2CEnv", "PlugBlindEnv", "PlugClearEnv", "PlugEnv"]
