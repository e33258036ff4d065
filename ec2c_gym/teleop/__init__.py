"""Scripted teleoperators and the rollout/replay helpers."""

from ec2c_gym.teleop.base import Episode, Replay, ScriptedOperator, rollout
from ec2c_gym.teleop.conveyor import ConveyorOperator
from ec2c_gym.teleop.lookup import make_operator, operator_class
from ec2c_gym.teleop.microwave import MicrowaveOperator
from ec2c_gym.teleop.plug import PlugOperator
from ec2c_gym.teleop.plug_blind import PlugBlindOperator
from ec2c_gym.teleop.stages import StageStart
from ec2c_gym.teleop.toss import TossOperator
from ec2c_gym.teleop.wipe import WipeOperator

__all__ = [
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
    "operator_class",
    "rollout",
]
