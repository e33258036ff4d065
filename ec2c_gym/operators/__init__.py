"""Scripted operators (a privileged expert per task, the human model over them, the
observation-only form) and the rollout/replay helpers."""

from ec2c_gym.operators.base import Episode, Replay, ScriptedOperator, rollout
from ec2c_gym.operators.conveyor import ConveyorOperator
from ec2c_gym.operators.lookup import make_operator, operator_class
from ec2c_gym.operators.microwave import MicrowaveOperator
from ec2c_gym.operators.plug import PlugOperator
from ec2c_gym.operators.plug_blind import PlugBlindOperator
from ec2c_gym.operators.toss import TossOperator
from ec2c_gym.operators.wipe import WipeOperator

__all__ = [
    "ConveyorOperator",
    "Episode",
    "MicrowaveOperator",
    "PlugBlindOperator",
    "PlugOperator",
    "Replay",
    "ScriptedOperator",
    "TossOperator",
    "WipeOperator",
    "make_operator",
    "operator_class",
    "rollout",
]
