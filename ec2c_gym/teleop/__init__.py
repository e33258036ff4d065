"""Scripted teleoperators and the rollout/replay helpers."""

from ec2c_gym.teleop.base import Episode, Replay, ScriptedOperator, rollout
from ec2c_gym.teleop.plug import PlugOperator

#: The scripted operator of each registered task id.
OPERATORS: dict[str, type[ScriptedOperator]] = {
    "EC2C-PlugClear-v0": PlugOperator,
    "EC2C-PlugBlind-v0": PlugOperator,
}


def make_operator(env_id: str) -> ScriptedOperator:
    """The default scripted operator of ``env_id``."""
    try:
        return OPERATORS[env_id]()
    except KeyError:
        raise ValueError(
            f"no scripted operator for {env_id!r}; known: {sorted(OPERATORS)}"
        ) from None


__all__ = [
    "OPERATORS",
    "Episode",
    "PlugOperator",
    "Replay",
    "ScriptedOperator",
    "make_operator",
    "rollout",
]
