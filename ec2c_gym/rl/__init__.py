"""Reinforcement learning on the EC2C envs with stable-baselines3.

* :mod:`ec2c_gym.rl.actions`: relative and normalised command interfaces (single and vector);
* :mod:`ec2c_gym.rl.observations`: the keys a policy and a normaliser see, flattening;
* :mod:`ec2c_gym.rl.sb3`: an SB3 ``VecEnv`` over the vector env (:func:`make_vec_env`);
* :mod:`ec2c_gym.rl.train`: ``ec2c-gym rl`` (PPO or SAC with evaluation, checkpoints, logs).

The rewards themselves are the envs' (dense staged terms, see the README's Rewards section).
Needs the ``rl`` extra (``pip install -e ".[rl]"``) for SB3; the action and observation
wrappers need only Gymnasium.
"""

from __future__ import annotations

from ec2c_gym.rl.actions import (
    CommandWrapper,
    NormalizedCommand,
    NormalizedMapping,
    RelativeCommand,
    RelativeMapping,
    VectorCommandWrapper,
)
from ec2c_gym.rl.observations import (
    POLICY_KEYS,
    ObservationSelector,
    VectorObservationSelect,
    select_observation,
)


def make_vec_env(*args, **kwargs):
    """:func:`ec2c_gym.rl.sb3.make_vec_env` (imported on use: it needs stable-baselines3)."""
    from ec2c_gym.rl.sb3 import make_vec_env as make

    return make(*args, **kwargs)


__all__ = [
    "POLICY_KEYS",
    "CommandWrapper",
    "NormalizedCommand",
    "NormalizedMapping",
    "ObservationSelector",
    "RelativeCommand",
    "RelativeMapping",
    "VectorCommandWrapper",
    "VectorObservationSelect",
    "make_vec_env",
    "select_observation",
]
