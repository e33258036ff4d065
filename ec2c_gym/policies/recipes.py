"""The recipe each task's best learned policy was measured with: what ``ec2c-gym train`` trains
when its flags do not say.

A :class:`Recipe` is the backbone, T_obs, the committed prefix and the memories of a task-state
policy (``--obs state``); :data:`RECIPES` holds one for every registered id, each with the
measurement that chose it (``docs/policies.md``, "The recipe a task measured best with", lists
them as commands; ``tests/test_recipes.py`` checks the list against this table). A flag given
on the command line wins over its recipe's value. Camera policies (``--obs images``) take the
plain defaults (:data:`PLAIN`): no recipe has been measured stronger than them from pixels.
A study (``ec2c-gym reproduce``) trains its tables' backbone, the MLP by default; with
``--policy recipe`` every cell trains its task's recipe: its backbone, memory and kept estimate,
on demonstrations by its recorder, while T_obs and the committed prefix stay the table's rows'
(:class:`ec2c_gym.studies.tables.Budget`).
"""

from __future__ import annotations

from dataclasses import dataclass

from ec2c_gym.envs.registry import CONVEYOR_SORT, MICROWAVE, PLUG_BLIND, PLUG_CLEAR, TOSS, WIPE


@dataclass(frozen=True)
class Recipe:
    """A task-state policy's training settings (the ``ec2c-gym train`` flags of the same names).

    Attributes:
        policy: the backbone.
        obs_history: T_obs, model steps.
        inpaint: trained with the committed prefix (then evaluated in ``inpaint`` mode by
            default).
        memory: earlier frames of the policy's memory (0: none).
        memory_of: what they hold (``"all"`` or ``"task"``).
        kept: the policy reads the task's kept estimate (a keyframe memory).
        measured: what chose it, and where it is written.
        expert_demos: measured on demonstrations by the observation-only expert
            (``ec2c-gym record --expert``) rather than the scripted operator (``ec2c-gym
            train`` says so when it trains it; a study records them so).
    """

    policy: str = "mlp"
    obs_history: int = 1
    inpaint: bool = False
    memory: int = 0
    memory_of: str = "all"
    kept: bool = False
    measured: str = ""
    expert_demos: bool = False

    @property
    def recorded_with(self) -> str:
        """The ``ec2c-gym record`` flags of the demonstrations it was measured on ("": none)."""
        return "--expert" if self.expert_demos else ""

    def flags(self) -> str:
        """The ``ec2c-gym train`` flags that give this recipe over the plain defaults."""
        out = [f"--policy {self.policy}"] if self.policy != PLAIN.policy else []
        if self.obs_history != PLAIN.obs_history:
            out.append(f"--obs-history {self.obs_history}")
        if self.inpaint:
            out.append("--inpaint")
        if self.memory:
            out.append(f"--memory {self.memory}")
            if self.memory_of != PLAIN.memory_of:
                out.append(f"--memory-of {self.memory_of}")
        if self.kept:
            out.append("--kept")
        return " ".join(out)

    def describe(self) -> str:
        """One line: the backbone and what it adds."""
        parts = [self.policy, f"T_obs {self.obs_history}"]
        if self.inpaint:
            parts.append("committed prefix")
        if self.memory:
            parts.append(f"memory {self.memory} ({self.memory_of})")
        if self.kept:
            parts.append("kept estimate")
        return ", ".join(parts)


#: The plain defaults: the MLP, T_obs 1, no prefix, no memory.
PLAIN = Recipe(measured="the fast baseline")

#: Each registered id's recipe (held-out seeds from 1,000,000, 3 training seeds pooled).
RECIPES: dict[str, Recipe] = {
    PLUG_CLEAR: Recipe(
        "flow",
        measured="EC2C 53/60 against the MLP's 43/60, E2C 38/60 against 33/60, C2C 56/60 "
        "against 31/60 (docs/results/flow_contact_cells_v8.md)",
    ),
    PLUG_BLIND: Recipe(
        "flow",
        memory=8,
        memory_of="task",
        measured="E2C 48/60 and EC2C 45/60 on 200 demonstrations by the observation-only "
        "expert, against the MLP's 0-5/20 on them; the same flow on the scripted operator's "
        "5/20 (docs/results/expert_demos_plugblind_v8.md); on the main table's 400 expert "
        "demonstrations E2C 47/60, EC2C 46/60 (docs/results/recipe_plug_cells_v8.md)",
        expert_demos=True,
    ),
    CONVEYOR_SORT: Recipe(
        obs_history=9,
        inpaint=True,
        measured="EC2C inpainting: sorted 127 of the 127 placed (docs/results.md, dynamic_tasks)",
    ),
    WIPE: Recipe(measured="EC2C strict 60/60 with the plain defaults (docs/results.md)"),
    TOSS: Recipe(
        "flow",
        obs_history=9,
        inpaint=True,
        measured="EC2C inpainting 52/60 against the MLP's 25/60 "
        "(docs/results/toss_flow_seeds12_v7.md)",
    ),
    MICROWAVE: Recipe(
        "flow",
        measured="every stage 60/60 for EC2C and C2C, the Grasp included (the MLP's Grasp "
        "37/60, 52/60; docs/results/flow_microwave_v7.md)",
    ),
}


def recipe(env_id: str, obs: str = "state") -> Recipe:
    """The recipe of ``env_id`` for a policy reading ``obs`` (:data:`PLAIN` for cameras or an
    id without one)."""
    return RECIPES.get(env_id, PLAIN) if obs == "state" else PLAIN


__all__ = ["PLAIN", "RECIPES", "Recipe", "recipe"]
