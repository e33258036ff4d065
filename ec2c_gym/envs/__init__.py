"""The environments' machinery: the single env base, the vector env, the registry.

Each task's env class sits beside its task in ``ec2c_gym.tasks.<task>`` (re-exported by
``ec2c_gym``); the registry (:mod:`ec2c_gym.envs.registry`) names them all. This package's
``__init__`` imports only what the task modules build on, so that a task module can import
the env base without a cycle.
"""

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.vector import EC2CVectorEnv, vector_entry_point

__all__ = ["EC2CEnv", "EC2CVectorEnv", "vector_entry_point"]
