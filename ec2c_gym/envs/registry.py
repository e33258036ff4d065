"""The registry: one entry per environment id (env class, scripted operator, dataset task text).

Every id the package uses is read from here, by name (:data:`PLUG_CLEAR` ...), so a version bump
is one edit of :data:`VERSION` (every task) or of :data:`TASK_VERSIONS` (one task's own change,
as Gymnasium versions each env). :func:`register_all` registers the ids with Gymnasium (the single
env as ``entry_point``, the vector env as ``vector_entry_point``); importing ``ec2c_gym`` calls
it. The operator is named by an entry point (``"module:Class"``), as Gymnasium names an env,
because operators sit above the envs: :meth:`EnvEntry.operator_class` resolves it when called
(:func:`ec2c_gym.operators.make_operator` makes one).
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Any

from gymnasium.envs.registration import register, registry

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.vector import vector_entry_point
from ec2c_gym.tasks.conveyor import ConveyorSortEnv
from ec2c_gym.tasks.microwave import MicrowaveEnv
from ec2c_gym.tasks.plug import PlugBlindEnv, PlugClearEnv
from ec2c_gym.tasks.toss import TossEnv
from ec2c_gym.tasks.wipe import WipeEnv

#: The version of the changes every task shares (``EC2C-<Name>-v<VERSION>``); see
#: ``CHANGELOG.md``.
VERSION = 7
#: Tasks whose own changes put them past :data:`VERSION` (their docstrings' Version History
#: names each change): the plugs' v8 is the prongs' lead-in.
TASK_VERSIONS: dict[str, int] = {"PlugClear": 8, "PlugBlind": 8}


def env_id(name: str) -> str:
    """The registered id of task ``name`` (``"Wipe"`` -> ``"EC2C-Wipe-v7"``)."""
    return f"EC2C-{name}-v{TASK_VERSIONS.get(name, VERSION)}"


PLUG_CLEAR = env_id("PlugClear")
PLUG_BLIND = env_id("PlugBlind")
CONVEYOR_SORT = env_id("ConveyorSort")
WIPE = env_id("Wipe")
TOSS = env_id("Toss")
MICROWAVE = env_id("Microwave")


@dataclass(frozen=True)
class EnvEntry:
    """One registered id."""

    id: str
    env_class: type[EC2CEnv]
    #: Entry point (``"module:Class"``) of the task's scripted operator (the recording default).
    operator: str
    #: The dataset's per-frame language instruction (LeRobot's ``task``).
    task_text: str

    @property
    def max_episode_steps(self) -> int:
        """The time limit in control ticks (the task's ``episode_s`` at 60 Hz)."""
        return self.env_class.task_class.episode_steps()

    def operator_class(self) -> type[Any]:
        """The class :attr:`operator` names. Its module is imported here, on the call: the
        operators import the envs, so an env module importing them at its top would be a cycle."""
        module, _, name = self.operator.partition(":")
        return getattr(importlib.import_module(module), name)

    def keyword_defaults(self) -> dict[str, Any]:
        """Every ``gym.make`` keyword that has a default (the env's and its task's), with it."""
        defaults: dict[str, Any] = {}
        classes = (*self.env_class.__mro__, *self.env_class.task_class.__mro__)
        for fn in (cls.__dict__["__init__"] for cls in classes if "__init__" in cls.__dict__):
            for p in inspect.signature(fn).parameters.values():
                if p.default is not inspect.Parameter.empty:
                    defaults.setdefault(p.name, p.default)
        return defaults


_ENTRIES = (
    EnvEntry(
        PLUG_CLEAR,
        PlugClearEnv,
        "ec2c_gym.operators.plug:PlugOperator",
        "Grasp the two-prong plug and insert it into the socket.",
    ),
    EnvEntry(
        PLUG_BLIND,
        PlugBlindEnv,
        "ec2c_gym.operators.plug_blind:PlugBlindOperator",
        "Grasp the flanged plug and insert it into the socket.",
    ),
    EnvEntry(
        CONVEYOR_SORT,
        ConveyorSortEnv,
        "ec2c_gym.operators.conveyor:ConveyorOperator",
        "Pick the box from the conveyor and drop it in the bin for its weight.",
    ),
    EnvEntry(
        WIPE,
        WipeEnv,
        "ec2c_gym.operators.wipe:WipeOperator",
        "Wipe the ink off the top of the microwave.",
    ),
    EnvEntry(
        TOSS,
        TossEnv,
        "ec2c_gym.operators.toss:TossOperator",
        "Grasp the cube and toss it into the bin.",
    ),
    EnvEntry(
        MICROWAVE,
        MicrowaveEnv,
        "ec2c_gym.operators.microwave:MicrowaveOperator",
        "Press the button to open the microwave, put the object inside, close it.",
    ),
)

#: Every registered id, in the order the docs and the demo list them.
REGISTRY: dict[str, EnvEntry] = {e.id: e for e in _ENTRIES}


def entry(env_id: str) -> EnvEntry:
    """The entry of a registered id (``ValueError`` naming the known ids otherwise)."""
    try:
        return REGISTRY[env_id]
    except (KeyError, TypeError):
        raise ValueError(f"unknown env {env_id!r}; known: {', '.join(REGISTRY)}") from None


def register_all() -> None:
    """Register every id with Gymnasium (idempotent)."""
    for e in _ENTRIES:
        if e.id in registry:
            continue
        register(
            id=e.id,
            entry_point=f"{e.env_class.__module__}:{e.env_class.__name__}",
            max_episode_steps=e.max_episode_steps,
            vector_entry_point=vector_entry_point(e.env_class),
        )


__all__ = [
    "CONVEYOR_SORT",
    "MICROWAVE",
    "PLUG_BLIND",
    "PLUG_CLEAR",
    "REGISTRY",
    "TASK_VERSIONS",
    "TOSS",
    "VERSION",
    "WIPE",
    "EnvEntry",
    "entry",
    "env_id",
    "register_all",
]
