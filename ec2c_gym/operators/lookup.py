"""The scripted operator of a registered id, resolved from its registry entry."""

from __future__ import annotations

from ec2c_gym.envs.registry import entry
from ec2c_gym.operators.base import ScriptedOperator


def operator_class(env_id: str) -> type[ScriptedOperator]:
    """The scripted operator class of a registered id (its registry entry's ``operator``)."""
    return entry(env_id).operator_class()


def make_operator(env_id: str) -> ScriptedOperator:
    """The default scripted operator of ``env_id`` (``ValueError`` for an unknown id)."""
    return operator_class(env_id)()


__all__ = ["make_operator", "operator_class"]
