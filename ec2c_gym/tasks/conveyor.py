"""Conveyor weight sorting (the paper's Conveyor Weight Sorting): mass from the arm's response.

The compiled hooks are ``rust/tasks/conveyor.rs``. The record's params: ``heavy`` (the box's
mass class), ``object_mass`` (kg); live: ``grasped`` (sticky: the box has been lifted between
both fingers; only a carried box is sorted).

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

#: Belt line: the belt's centre line (x, m) and the height of its top surface (m).
BELT_X = 0.32
BELT_TOP_Z = 0.045
#: Half sizes (m) of the object box along x, y (the finger-closing direction) and z.
OBJECT_HALF = (0.02, 0.0175, 0.025)
#: Height of the object's centre when it rests on the belt (m).
OBJECT_REST_Z = BELT_TOP_Z + OBJECT_HALF[2]
#: The box's width across the fingers (m).
OBJECT_WIDTH_M = 2 * OBJECT_HALF[1]
#: Range (m) of the object's start position along the belt (y), upstream of the arm.
START_Y_RANGE = (0.14, 0.22)
#: Half-range (m) of the object's lateral start offset from the belt centre line (x).
LATERAL_RANGE = 0.01
#: Bin centres (x, y, floor top z; m): light objects go left (+y), heavy ones right (-y).
LIGHT_BIN = (0.48, 0.12, 0.005)
HEAVY_BIN = (0.48, -0.12, 0.005)
#: Inner half-width (m) and wall-top height (m) of both bins.
BIN_INNER_HALF = 0.055
BIN_RIM_Z = 0.07
#: The object counts as lifted once its centre is this far above its resting height (m).
LIFT_HEIGHT = 0.02
#: Lift (m) above the belt at which the reward's lift term is full (the carry clears the bins).
CARRY_LIFT_M = 0.1
#: The vertical mismatch C - E (m) above which an observer takes a lifted box for the heavy one:
#: the arm sags further under it. Midway between the classes' static sag at the end of the
#: operator's hold, where it picks the bin (seeds 0-15, bare operator: light 1.85-1.98 mm, heavy
#: 4.19-4.82 mm; with the human model, judged while the delayed hand still rises, they overlap:
#: light 1.51-4.02, heavy 2.44-5.86). The peak during the lift (16 against 18 mm bare) overlaps
#: far more under the human model's lift-time variation.
HEAVY_SAG_M = 0.0031


#: ConveyorSort's hidden parameters (:mod:`ec2c_gym.tasks.hidden`): the range at
#: ``contact_variation`` 1 and why. The box's mass is the task's own cue (its class is what the
#: sag tells), so it is not varied here; the servo's gain (every arm's) blurs that cue.
HIDDEN = (
    Hidden(
        "box_friction", "geom_friction", ("object_box",), "scale", -0.25, 0.25,
        reason="Cardboard, plastic or taped boxes: +-25 % of the friction that drags the box "
        "with the belt and holds it in the grasp.",
    ),
)  # fmt: skip


class ConveyorSortTask(Task):
    """Grasp the box from the belt and drop it into the bin for its mass."""

    kind: ClassVar[str] = "conveyor"
    xml_file: ClassVar[str] = "tasks/conveyor_sort.xml"
    task_state_layout: ClassVar[tuple[tuple[str, int], ...]] = (
        ("box_position", 3),
        ("box_quaternion", 4),
        ("box_velocity", 3),
        ("light_bin", 3),
        ("heavy_bin", 3),
        ("tcp", 3),
    )
    #: The head camera tracks the box on the belt (position, quaternion, velocity from its
    #: track); the bins are fixtures the experimenter placed and measured: exact. Then the
    #: gripper as the head camera sees it (its TCP).
    state_kinds: ClassVar[str] = "head:pppqqqqvvvxxxxxxhhh"
    hidden: ClassVar[tuple[Hidden, ...]] = HIDDEN
    stage_names: ClassVar[tuple[str, ...]] = ("grasped", "placed", "sorted")
    episode_s: ClassVar[float] = 10.0
    reward_weights: ClassVar[dict[str, float]] = {
        "reach": 1.0,
        "grasp": 1.0,
        "lift": 1.0,
        "carry": 2.0,
        "place": 3.0,
        "success": 10.0,
    }
    reset_options: ClassVar[dict[str, str]] = {"heavy": "bool: force the heavy (True) or light box"}

    def __init__(
        self,
        *,
        conveyor_speed: float = 0.08,
        object_masses: tuple[float, float] | list[float] = (0.05, 0.35),
    ) -> None:
        self.conveyor_speed = check_range("conveyor_speed", conveyor_speed, 0.0, 0.1, "m/s")
        if isinstance(object_masses, (str, bytes)) or not hasattr(object_masses, "__len__"):
            raise ValueError(
                f"object_masses must be a pair (light, heavy) in kg, got {object_masses!r}"
            )
        if len(object_masses) != 2:
            raise ValueError(
                f"object_masses must be a pair (light, heavy) in kg, got {len(object_masses)} "
                "values"
            )
        light = check_range("object_masses light mass", object_masses[0], 0.01, 1.0, "kg")
        heavy = check_range("object_masses heavy mass", object_masses[1], 0.01, 1.0, "kg")
        if not light < heavy:
            raise ValueError(
                f"object_masses must be (light, heavy) with light < heavy, got ({light}, {heavy})"
            )
        self.object_masses = (light, heavy)

    def resolve(self, model: mujoco.MjModel, arms: list[Arm]) -> None:
        self.obj_body = int(model.body("object").id)
        self.obj_qpos, obj_qvel = free_joint_slices(model, "object_free")
        self.obj_pos = slice(self.obj_qpos.start, self.obj_qpos.start + 3)
        self.obj_qvel = slice(obj_qvel.start, obj_qvel.start + 3)
        belt = model.joint("belt_slide")
        self.belt_qpos = int(belt.qposadr[0])
        self.belt_dof = int(belt.dofadr[0])
        self.belt_act = int(model.actuator("belt_drive").id)
        self.touch = sensor_adrs(model, "object_touch_left", "object_touch_right")
        self.tcp = arms[0].tcp_site
        self.arm = arms[0]

    def hooks_config(self) -> dict[str, Any]:
        return {
            **grip_config(self.arm, self.touch, self.tcp, OBJECT_WIDTH_M),
            "object_qpos": self.obj_qpos.start,
            "object_qvel": self.obj_qvel.start,
            "rest_z": OBJECT_REST_Z,
            "lift_height": LIFT_HEIGHT,
            "carry_lift": CARRY_LIFT_M,
            "rim_z": BIN_RIM_Z,
            "bin_half": BIN_INNER_HALF,
            "bins": [*LIGHT_BIN, *HEAVY_BIN],
        }

    def check_options(self, options: dict[str, Any]) -> None:
        if "heavy" in options and not isinstance(options["heavy"], (bool, np.bool_)):
            raise ValueError(f"options['heavy'] must be a bool, got {options['heavy']!r}")

    def reset(
        self, data: mujoco.MjData, rng: np.random.Generator, options: dict[str, Any]
    ) -> TaskRecord:
        heavy = bool(rng.integers(2))
        y0 = rng.uniform(*START_Y_RANGE)
        x0 = BELT_X + rng.uniform(-LATERAL_RANGE, LATERAL_RANGE)
        # Forcing the mass leaves the rest of the scene as the same seed draws it.
        heavy = bool(options.get("heavy", heavy))
        # Belt and box move together from the first tick: no slip at the start.
        v = -self.conveyor_speed
        data.qpos[self.belt_qpos] = 0.0
        data.qvel[self.belt_dof] = v
        data.ctrl[self.belt_act] = v
        data.qpos[self.obj_qpos] = (x0, y0, OBJECT_REST_Z, 1.0, 0.0, 0.0, 0.0)
        data.qvel[self.obj_qvel] = (0.0, v, 0.0)
        return self.new_record(heavy=heavy, object_mass=self.object_masses[int(heavy)])

    def episode_masses(self, record: TaskRecord) -> dict[int, float]:
        return {self.obj_body: record.object_mass}

    def believe(
        self, model: mujoco.MjModel, data: mujoco.MjData, record: TaskRecord, seen: Observed
    ) -> None:
        """The box at its estimated pose and linear velocity, the belt at its configured speed
        (a setting of the scene, like the bins), and the mass class from the arm's sag while the
        box is seen lifted (:data:`HEAVY_SAG_M`; light before it is lifted)."""
        s, slot = seen.task_state, self.state_slices
        data.qpos[self.obj_qpos] = pose(s)
        data.qvel[self.obj_qvel] = s[slot["box_velocity"]]
        data.qvel[self.belt_dof] = -self.conveyor_speed
        lifted = float(s[slot["box_position"]][2]) > OBJECT_REST_Z + LIFT_HEIGHT
        heavy = lifted and float(seen.mismatch()[2]) > HEAVY_SAG_M
        record.heavy, record.object_mass = heavy, self.object_masses[int(heavy)]

    # ------------------------------------------------------------------ accessors
    def object_position(self, data: SimData) -> np.ndarray:
        """True position of the box's centre (m, base frame)."""
        return data.qpos[self.obj_pos].copy()

    def object_velocity(self, data: SimData) -> np.ndarray:
        """True linear velocity of the box's centre (m/s, base frame)."""
        return data.qvel[self.obj_qvel].copy()

    def belt_velocity(self, data: SimData) -> float:
        """Velocity of the belt surface along y (m/s; negative: toward the robot's right)."""
        return float(data.qvel[self.belt_dof])

    def target_bin(self, record: TaskRecord) -> np.ndarray:
        """Centre (x, y, floor z) of the bin this episode's box belongs in (privileged)."""
        return np.array(HEAVY_BIN if record.heavy else LIGHT_BIN)

    def episode_params(self, record: TaskRecord) -> dict[str, Any]:
        return {
            "object_mass": record.object_mass,
            "object_masses": list(self.object_masses),
            "heavy": record.heavy,
        }


# ---------------------------------------------------------------------- the env
@documented
class ConveyorSortEnv(EC2CEnv):
    """Grasp a 50 g or 350 g box from a moving conveyor and drop it into the bin for its mass.

    ## Description
    A single ARX-R5-like arm (position servos with finite gains, 90 % gravity compensation and
    30 ms command latency by default) faces a conveyor that runs along its base y axis at
    x = 0.32 m, from its left (+y) to its right (-y), at ``conveyor_speed`` (default 8 cm/s).
    Each episode one box (40 x 35 x 50 mm) arrives on the belt; it weighs 50 g or 350 g
    (``object_masses``, drawn with equal probability per episode) and looks exactly the same
    either way. The arm must grasp the moving box (the gripper commanded narrower than the box,
    so that the servo clamps it), lift it and drop it into the bin for its mass: the **light
    bin** (blue, at (0.48, +0.12) m, the robot's left) or the **heavy bin** (red, at
    (0.48, -0.12) m, its right). Nothing in the observation reveals the mass except the arm's own
    response: the heavier box makes the execution sag further below the command while it is
    lifted (the paper's vertical mismatch peak, ``info["mismatch"][2]``).

    The conveyor is physical: the belt surface is a 1.6 m slab on a slide joint driven by a stiff
    velocity actuator (``belt_drive``); the box rests on it and is carried by friction alone, so
    it moves with the belt while it lies on it and stops being carried once it is lifted.

    ## Action Space
    Roll-pitch-yaw is extrinsic XYZ; the identity orientation points the gripper straight down
    with the fingers opening along y (along the belt). Commands outside the workspace
    (``robot.constants.WORKSPACE_LOW/HIGH``) are clipped and flagged in
    ``info["command_clipped"]``. Non-finite or wrongly shaped actions raise ``ValueError``. The
    belt is not commanded: it runs at ``conveyor_speed``.

    ## Observation Space
    The box as the head camera sees it: its extrinsic error (0.5 degrees, 3 mm per axis, per
    episode), 1 mm of jitter on the position and 9 mm/s on the velocity; the bins' centres,
    placed by the experimenter, exact; never the mass. With ``cameras``, the box is rendered
    identically whatever its mass. The paper uses ``obs_history=9`` for this task.

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, pointing down, gripper
    20 mm open). The box rests on the belt with its centre uniform in y in [0.14, 0.22] m and in
    x in 0.32 +- 0.01 m, moving with the belt. Its mass is one of ``object_masses`` with equal
    probability (``reset(options={"heavy": True})`` forces the heavy one; the rest of the scene is
    drawn as for the same seed either way).

    ## Episode End
    Terminated on success: the box lies inside the correct bin (below its rim, not held by the
    gripper).

    ## Stages
    The stages score the paper's Table 4 (Grasp, Place, Sort). Later stages imply the earlier
    ones: a box counts as placed only if the arm carried it (``grasped`` is sticky), so one
    knocked off the belt into a bin is neither placed nor sorted.

    ## Arguments
    ``conveyor_speed`` (m/s, in [0, 0.1]) and ``object_masses`` (kg, ``(light, heavy)``, each in
    [0.01, 1.0], light < heavy).
    """

    __doc__ += hidden_section(ConveyorSortTask.hidden)
    __doc__ += version_history(v1="only a carried box is placed.")

    #: The Rewards table's value per step of each term (the weights are the task's).
    reward_doc: ClassVar[dict[str, str]] = {
        "reach": "closeness(TCP to the box centre, 0.1 m); 1 once the box has been carried",
        "grasp": "1 while the box is held (both fingers touch it, open at least half its width)",
        "lift": "while held: the box's lift above the belt / 10 cm, up to 1",
        "carry": "while held 2 cm up: closeness(box to its correct bin, horizontally, 0.2 m)",
        "place": "1 while a carried box lies in a bin",
        "success": "1 when it lies in the correct bin (the episode then ends)",
    }
    #: The meaning of each ``info["stages"]`` key.
    stage_doc: ClassVar[dict[str, str]] = {
        "grasped": "the box has been lifted at least 2 cm off the belt between both fingers",
        "placed": "it lies in either bin, below the rim and released",
        "sorted": "it lies in the bin for its mass (``is_success``)",
    }

    task_class: ClassVar[type[ConveyorSortTask]] = ConveyorSortTask
    task: ConveyorSortTask
