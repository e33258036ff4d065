"""Scripted teleoperators and the rollout/replay helpers."""

from ec2c_gym.teleop.base import Episode, Replay, ScriptedOperator, rollout
from ec2c_gym.teleop.conveyor import ConveyorOperator
from ec2c_gym.teleop.microwave import MicrowaveOperator
from ec2c_gym.teleop.plug import PlugBlindOperator, PlugOperator
from ec2c_gym.teleop.toss import TossOperator
from ec2c_gym.teleop.wipe import WipeOperator

#: The scripted operator of each registered task id.
OPERATORS: dict[str, type[ScriptedOperator]] = {
    "EC2C-PlugClear-v4": PlugOperator,
    "EC2C-PlugBlind-v4": PlugBlindOperator,
    "EC2C-ConveyorSort-v4": ConveyorOperator,
    "EC2C-Wipe-v4": WipeOperator,
    "EC2C-Toss-v4": TossOperator,
    "EC2C-Microwave-v4": MicrowaveOperator,
}


def make_operator(env_id: str) -> ScriptedOperator:
    """The default scripted operator of ``env_id``."""
    try:
        return OPERATORS[env_id]()
    except KeyError:
        raise ValueError(
            f"no scripted operator for {env_id!r}; known: {sorted(OPERATORS)}"
        ) from None


# After make_operator: a stage start runs the task's operator.
from ec2c_gym.teleop.stages import StageStart  # noqa: E402

__all__ = [
    "OPERATORS",
    "ConveyorOperator",
    "Episode",
    "MicrowaveOperator",
    "PlugBlindOperator",
    "PlugOperator",
    "Replay",
    "ScriptedOperator",
    "StageStart",
    "TossOperator",
    "WipeOperator",
    "make_operator",
    "rollout",
]
