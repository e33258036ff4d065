"""Bimanual microwave sequence: press the stiff button, place the object inside, close the door.

The compiled hooks are ``rust/tasks/microwave.rs``, the latch mechanism included: the button
pressed to its trigger depth releases the latch (an equality constraint), and a door pushed
shut after it had been opened re-engages it. The record has no params; live, each sticky once
reached: ``opened``, ``grasped`` (the object lifted between both fingers), ``latched_again``.

The env class (its Gymnasium docstring's prose, reward and stage descriptions, Version
History) follows the task at the end of the module: :func:`~ec2c_gym.envs.docstrings.documented`
writes the rest of its docstring from the task.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.docstrings import documented
from ec2c_gym.envs.versions import version_history
from ec2c_gym.robot.checks import check_range
from ec2c_gym.tasks.base import (
    SimData,
    Task,
    TaskRecord,
    free_joint_slices,
    grip_config,
    sensor_adrs,
)
from ec2c_gym.tasks.hidden import Hidden, hidden_section
from ec2c_gym.tasks.observed import Observed, pose

if TYPE_CHECKING:
    import mujoco

    from ec2c_gym.robot.arm import Arm

#: Nominal object position on the table (m, world frame) before randomisation.
OBJECT_XY = np.array([0.22, -0.33])
OBJECT_REST_Z = 0.025
#: The object's width across the fingers (m).
OBJECT_WIDTH_M = 0.03
#: Button depth (m) at which the latch releases: about 10 N against the preloaded spring.
BUTTON_TRIGGER_M = 0.0055
#: Door angle (rad) that counts as open, and below which a door pushed shut latches again.
DOOR_OPEN_RAD = 0.5
DOOR_LATCH_RAD = 0.03
#: The cavity (m, world frame): x, y, z bounds of the space inside the microwave.
CAVITY_LOW = (0.37, -0.12, 0.02)
CAVITY_HIGH = (0.57, 0.12, 0.22)
CAVITY_CENTRE = tuple(0.5 * (lo + hi) for lo, hi in zip(CAVITY_LOW, CAVITY_HIGH, strict=True))
#: Base position of each arm in the world (m), from microwave.xml's mounts.
ARM_BASES: dict[str, tuple[float, float, float]] = {
    "left/": (0.0, 0.25, 0.0),
    "right/": (0.0, -0.25, 0.0),
}


#: The microwave's hidden parameters (:mod:`ec2c_gym.tasks.hidden`): the ranges at
#: ``contact_variation`` 1 and why. The first two decide the force that opens the door.
HIDDEN = (
    Hidden(
        "button_stiffness", "jnt_stiffness", ("button_slide",), "scale", -0.25, 0.25,
        reason="Return springs of consumer buttons hold their rate to about +-25 %.",
    ),
    Hidden(
        "button_preload", "qpos_spring", ("button_slide",), "offset", -0.001, 0.001, unit="m",
        reason="The spring's installed length varies +-1 mm with assembly: a preload of 1.8 to "
        "4.2 N instead of 3 N, so the trigger force ranges about 8.6 to 11.4 N.",
    ),
    Hidden(
        "door_spring", "jnt_stiffness", ("door_hinge",), "scale", -0.25, 0.25,
        reason="The hinge spring's rate: +-25 %, how hard the door swings open and resists "
        "being shut.",
    ),
    Hidden(
        "door_damping", "dof_damping", ("door_hinge",), "scale", -0.5, 0.5,
        reason="A hinge's lubrication and wear change its damping by a factor of about three.",
    ),
    Hidden(
        "object_mass", "body_mass", ("object",), "scale", -0.25, 0.25,
        reason="Objects of one look weigh 45 to 75 g (full or empty): the image does not say.",
    ),
    Hidden(
        "object_friction", "geom_friction", ("object_geom",), "scale", -0.25, 0.25,
        reason="The object's surface: +-25 % of the friction it slides and is gripped with.",
    ),
)  # fmt: skip


class MicrowaveTask(Task):
    """Press the button, place the object inside, close the door (two arms)."""

    kind: ClassVar[str] = "microwave"
    xml_file: ClassVar[str] = "tasks/microwave.xml"
    arm_prefixes: ClassVar[tuple[str, ...]] = ("left/", "right/")
    task_state_layout: ClassVar[tuple[tuple[str, int], ...]] = (
        ("object_position", 3),
        ("object_quaternion", 4),
        ("button_depth", 1),
        ("door_angle", 1),
        ("left_tcp", 3),
        ("right_tcp", 3),
    )
    #: The scene's head camera (fixed to the world between the two arms, so one calibration for
    #: the whole scene, not one per arm's base) sees the object's pose and the door; the door's
    #: angle is read against the oven in the same image (a joint angle: the rotation error turns
    #: both alike). The button's depth stays exact, as the per-entry model had it. Then both
    #: grippers as the head camera sees them (left TCP, right TCP).
    state_kinds: ClassVar[str] = "head:pppqqqqxjhhhhhh"
    hidden: ClassVar[tuple[Hidden, ...]] = HIDDEN
    stage_names: ClassVar[tuple[str, ...]] = ("open", "grasp", "place", "close")
    episode_s: ClassVar[float] = 30.0
    reward_weights: ClassVar[dict[str, float]] = {
        "reach_button": 1.0,
        "button": 1.0,
        "open": 2.0,
        "reach_object": 1.0,
        "grasp": 1.0,
        "carry": 2.0,
        "place": 3.0,
        "close": 2.0,
        "closed": 3.0,
        "success": 10.0,
    }

    def __init__(self, *, object_mass: float = 0.06) -> None:
        self.object_mass = check_range("object_mass", object_mass, 0.01, 0.5, "kg")

    def static_masses(self) -> dict[str, float]:
        return {"object": self.object_mass}

    def resolve(self, model: mujoco.MjModel, arms: list[Arm]) -> None:
        self.object_qpos, self.object_qvel = free_joint_slices(model, "object_free")
        self.button_dof = int(model.joint("button_slide").dofadr[0])
        self.door_dof = int(model.joint("door_hinge").dofadr[0])
        self.object_body = int(model.body("object").id)
        self.button_qpos = int(model.joint("button_slide").qposadr[0])
        self.door_qpos = int(model.joint("door_hinge").qposadr[0])
        self.latch = int(model.equality("door_latch").id)
        self.touch = sensor_adrs(model, "object_touch_left", "object_touch_right")
        self.button_body = int(model.body("button").id)
        self.door_body = int(model.body("door").id)
        # The right arm presses the button and carries the object (the left closes the door).
        self.right = arms[self.arm_prefixes.index("right/")]
        self.right_tcp = int(self.right.tcp_site)

    def hooks_config(self) -> dict[str, Any]:
        return {
            **grip_config(self.right, self.touch, self.right_tcp, OBJECT_WIDTH_M),
            "object_qpos": self.object_qpos.start,
            "object_body": self.object_body,
            "button_qpos": self.button_qpos,
            "door_qpos": self.door_qpos,
            "latch": self.latch,
            "button_body": self.button_body,
            "button_trigger": BUTTON_TRIGGER_M,
            "door_open": DOOR_OPEN_RAD,
            "door_latch": DOOR_LATCH_RAD,
            "cavity_low": CAVITY_LOW,
            "cavity_high": CAVITY_HIGH,
            "cavity_centre": CAVITY_CENTRE,
            "rest_z": OBJECT_REST_Z,
        }

    def reset(
        self, data: mujoco.MjData, rng: np.random.Generator, options: dict[str, Any]
    ) -> TaskRecord:
        xy = OBJECT_XY + rng.uniform(-0.02, 0.02, 2)
        data.qpos[self.object_qpos] = (xy[0], xy[1], OBJECT_REST_Z, 1.0, 0.0, 0.0, 0.0)
        data.eq_active[self.latch] = 1
        return self.new_record()

    def believe(
        self, model: mujoco.MjModel, data: mujoco.MjData, record: TaskRecord, seen: Observed
    ) -> None:
        """The object, the button and the door at their estimates (no velocity is estimated:
        0), and the latch as its mechanism implies from them: holding while the door is shut
        and the button short of its trigger depth (a door pushed shut after the button came
        back out has latched again)."""
        s, slot = seen.task_state, self.state_slices
        button, door = float(s[slot["button_depth"]][0]), float(s[slot["door_angle"]][0])
        data.qpos[self.object_qpos] = pose(s)
        data.qvel[self.object_qvel] = 0.0
        data.qpos[self.button_qpos], data.qpos[self.door_qpos] = button, door
        data.qvel[self.button_dof] = data.qvel[self.door_dof] = 0.0
        data.eq_active[self.latch] = int(door < DOOR_LATCH_RAD and button < BUTTON_TRIGGER_M)

    # ------------------------------------------------------------------ accessors
    def door_angle(self, data: SimData) -> float:
        """The door hinge's angle (rad, 0 shut)."""
        return float(data.qpos[self.door_qpos])

    def button_depth(self, data: SimData) -> float:
        """How far the button is pressed in (m)."""
        return float(data.qpos[self.button_qpos])

    def object_position(self, data: SimData) -> np.ndarray:
        """True position of the object (m, world frame)."""
        return data.xpos[self.object_body].copy()

    def latched(self, data: SimData) -> bool:
        """Whether the door latch currently holds the door shut."""
        return bool(data.eq_active[self.latch])

    def object_inside(self, data: SimData, record: TaskRecord) -> bool:
        """Whether the object's centre is inside the cavity."""
        return self.evaluate(data, record).measures["inside"] > 0.0

    def episode_params(self, record: TaskRecord) -> dict[str, Any]:
        return {"object_mass": self.object_mass}


# ---------------------------------------------------------------------- the env
@documented
class MicrowaveEnv(EC2CEnv):
    """Two arms open a latched microwave, put an object inside and close it again.

    ## Description
    The paper's long-horizon bimanual task. A stiff button (preloaded spring, about 10 N to
    trigger) on the microwave's control panel releases the door latch; a hinge spring then swings
    the door open. The object on the table must be grasped, placed inside, and the door pushed
    shut until it latches again. The button stage tests whether a policy keeps the operator's
    contact-generating command offset: the arm's execution stops at the button surface, and
    replaying it as a command never reaches the trigger depth. Each arm works in its own base
    frame (no common calibration, as in the paper): the right arm (bases at y = -0.25 m) presses
    the button and places the object, the left arm (y = +0.25 m) closes the door.

    ## Action Space
    Clipped to the workspace and flagged as for every EC2C env.

    ## Observation Space
    The task state is in the world (table) frame, as the scene's ``head`` camera (fixed to the
    world between the arms) sees it: its extrinsic error (0.5 degrees, 3 mm per axis, per
    episode) moves the object; the door's angle is relative to the oven and keeps only its
    jitter; the button's depth (m) is exact. Cameras: ``left/wrist``, ``right/wrist``,
    ``head``.

    ## Starting State
    Both arms at ``home``; door shut and latched; object (3 x 3 x 5 cm, 60 g) uniform in
    ``(0.22, -0.33) +- 0.02`` m on the table.

    ## Episode End
    Terminated on success: the door, opened at least 0.5 rad, is latched again with the object
    resting inside the cavity.

    ## Stages
    The paper's Table 3; success is all four.

    ## Arguments
    The env's keywords apply to both arms; ``object_mass`` (kg, in [0.01, 0.5]).
    """

    __doc__ += hidden_section(MicrowaveTask.hidden)
    __doc__ += version_history()

    #: The Rewards table's value per step of each term (the weights are the task's).
    reward_doc: ClassVar[dict[str, str]] = {
        "reach_button": "closeness(right TCP to the button, 0.1 m); 1 once the door has opened",
        "button": "button depth / trigger depth (5.5 mm), up to 1; 1 once the door has opened",
        "open": "1 once the door has opened (sticky)",
        "reach_object": "closeness(right TCP to the object, 0.1 m); 1 once it has been grasped",
        "grasp": "1 while the right gripper holds the object 2 cm up (both fingers touch it, "
        "open at least half its width)",
        "carry": "once grasped: closeness(object to the cavity's centre, 0.2 m)",
        "place": "1 while the object lies in the cavity, released",
        "close": "door opened and object inside: 1 - door angle / 0.5 rad (clipped)",
        "closed": "1 once the door has latched again (sticky)",
        "success": "1 when all four stages hold (the episode then ends)",
    }
    #: The meaning of each ``info["stages"]`` key.
    stage_doc: ClassVar[dict[str, str]] = {
        "open": "the door has opened past 0.5 rad (sticky)",
        "grasp": "the object has been lifted 2 cm between both fingers of the right gripper "
        "(sticky)",
        "place": "the object lies inside the cavity, touched by neither gripper, now",
        "close": "the door has latched again after opening (sticky)",
    }

    task_class: ClassVar[type[MicrowaveTask]] = MicrowaveTask
    task: MicrowaveTask
