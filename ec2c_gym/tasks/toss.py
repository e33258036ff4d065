"""Dynamic tossing (the paper's Dynamic Tossing): throw a cube into a bin beyond reach.

The compiled hooks are ``rust/tasks/toss.rs``. The record's params: ``bin_xy`` (the bin's
centre, m); live: ``grasped`` (sticky: the cube has been lifted between both fingers; only a
thrown cube lands).

The env class (its Gymnasium docstring's prose, reward and stage descriptions, Version
History) follows the task at the end of the module: :func:`~ec2c_gym.envs.docstrings.documented`
writes the rest of its docstring from the task.
"""

from __future__ import annotations

import math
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

#: Nominal cube position on the table (m, base frame) and its half size (m).
CUBE_XY = np.array([0.28, -0.10])
CUBE_HALF = 0.02
#: Edge of the cube (m): its width across the fingers.
CUBE_WIDTH_M = 2 * CUBE_HALF
#: Nominal bin centre (m, base frame) before randomisation.
BIN_XY = np.array([0.95, 0.0])
#: Inner half-width of the bin (m), the height of its floor's top and of its rim (m).
BIN_INNER_HALF = 0.11
BIN_FLOOR_Z = 0.01
BIN_RIM_Z = 0.08
#: The cube rests once slower than this (m/s) and turning slower than this (rad/s).
REST_SPEED = 0.05
REST_ANGVEL = 0.5
#: The arm's reach from the shoulder axis (m), for the docs and the tests.
ARM_REACH = 0.70


#: Toss's hidden parameters (:mod:`ec2c_gym.tasks.hidden`): the ranges at ``contact_variation``
#: 1 and why. Both change the cube's flight from the same swing.
HIDDEN = (
    Hidden(
        "cube_mass", "body_mass", ("toss_cube",), "scale", -0.25, 0.25,
        reason="Cubes of one size and colour from different materials or fillings: +-25 % of the "
        "mass, which loads the servo through the swing and changes the release speed.",
    ),
    Hidden(
        "cube_friction", "geom_friction", ("toss_cube_geom",), "scale", -0.25, 0.25,
        reason="The cube's surface and the fingers' wear: +-25 % of the friction that decides "
        "how it slips in the grasp at release and how it slides in the bin.",
    ),
)  # fmt: skip


class TossTask(Task):
    """Grasp the cube and throw it into the bin beyond the arm's reach."""

    kind: ClassVar[str] = "toss"
    xml_file: ClassVar[str] = "tasks/toss.xml"
    task_state_layout: ClassVar[tuple[tuple[str, int], ...]] = (
        ("cube_position", 3),
        ("cube_quaternion", 4),
        ("cube_velocity", 3),
        ("bin_centre", 3),
        ("tcp", 3),
    )
    #: The head camera sees the cube (pose and the velocity of its track) and the bin, whose
    #: place changes every episode (its floor's centre: a point); then the gripper (its TCP).
    state_kinds: ClassVar[str] = "head:pppqqqqvvvppphhh"
    hidden: ClassVar[tuple[Hidden, ...]] = HIDDEN
    #: From the side: the scene's overview camera stands where the bin is.
    overview_camera: ClassVar[str] = "toss_overview"
    stage_names: ClassVar[tuple[str, ...]] = ("grasped", "in_bin", "resting", "landed")
    episode_s: ClassVar[float] = 10.0
    reward_weights: ClassVar[dict[str, float]] = {
        "reach": 1.0,
        "grasp": 1.0,
        "toward": 2.0,
        "inside": 3.0,
        "success": 10.0,
    }

    def __init__(self, *, object_mass: float = 0.06, bin_range: float = 0.05) -> None:
        self.object_mass = check_range("object_mass", object_mass, 0.01, 0.3, "kg")
        self.bin_range = check_range("bin_range", bin_range, 0.0, 0.08, "m")

    def static_masses(self) -> dict[str, float]:
        return {"toss_cube": self.object_mass}

    def resolve(self, model: mujoco.MjModel, arms: list[Arm]) -> None:
        self.bin_mocap = int(model.body("bin").mocapid[0])
        self.cube_qpos, self.cube_qvel = free_joint_slices(model, "toss_cube_free")
        self.cube_body = int(model.body("toss_cube").id)
        self.touch = sensor_adrs(model, "cube_touch_left", "cube_touch_right")
        self.tcp = int(arms[0].tcp_site)
        self.arm = arms[0]

    def hooks_config(self) -> dict[str, Any]:
        return {
            **grip_config(self.arm, self.touch, self.tcp, CUBE_WIDTH_M),
            "cube_qpos": self.cube_qpos.start,
            "cube_qvel": self.cube_qvel.start,
            "cube_body": self.cube_body,
            "cube_half": CUBE_HALF,
            "bin_half": BIN_INNER_HALF,
            "floor_z": BIN_FLOOR_Z,
            "rim_z": BIN_RIM_Z,
            "rest_speed": REST_SPEED,
            "rest_angvel": REST_ANGVEL,
        }

    def reset(
        self, data: mujoco.MjData, rng: np.random.Generator, options: dict[str, Any]
    ) -> TaskRecord:
        cube = CUBE_XY + rng.uniform(-0.02, 0.02, 2)
        half_yaw = 0.5 * rng.uniform(-0.3, 0.3)
        data.qpos[self.cube_qpos] = (
            cube[0],
            cube[1],
            CUBE_HALF,
            math.cos(half_yaw),
            0.0,
            0.0,
            math.sin(half_yaw),
        )
        bin_xy = BIN_XY + rng.uniform(-self.bin_range, self.bin_range, 2)
        data.mocap_pos[self.bin_mocap, :2] = bin_xy
        return self.new_record(bin_xy=bin_xy)

    def believe(
        self, model: mujoco.MjModel, data: mujoco.MjData, record: TaskRecord, seen: Observed
    ) -> None:
        """The cube at its estimated pose and linear velocity (its spin is not estimated: 0),
        the bin at its estimated centre."""
        s, slot = seen.task_state, self.state_slices
        data.qpos[self.cube_qpos] = pose(s)
        data.qvel[self.cube_qvel] = (*s[slot["cube_velocity"]], 0.0, 0.0, 0.0)
        bin_xy = s[slot["bin_centre"]][:2]
        data.mocap_pos[self.bin_mocap, :2] = bin_xy
        record.bin_xy = bin_xy

    # ------------------------------------------------------------------ accessors
    def cube_position(self, data: SimData) -> np.ndarray:
        """True position of the cube's centre (m, base frame)."""
        return data.xpos[self.cube_body].copy()

    def cube_quaternion(self, data: SimData) -> np.ndarray:
        """True orientation (w, x, y, z) of the cube."""
        return data.qpos[self.cube_qpos][3:].copy()

    def cube_velocity(self, data: SimData) -> np.ndarray:
        """True linear (3) and angular (3) velocity of the cube."""
        return data.qvel[self.cube_qvel].copy()

    def bin_centre(self, record: TaskRecord) -> np.ndarray:
        """True centre of the bin's floor top (m, base frame)."""
        return np.array([*record.bin_xy, BIN_FLOOR_Z])

    def in_bin(self, data: SimData, record: TaskRecord) -> bool:
        """Whether the cube's centre is inside the bin's inner footprint and below its rim."""
        return self.evaluate(data, record).stages["in_bin"]

    def episode_params(self, record: TaskRecord) -> dict[str, Any]:
        return {"object_mass": self.object_mass}


# ---------------------------------------------------------------------- the env
@documented
class TossEnv(EC2CEnv):
    """Grasp a 40 mm cube and throw it into a bin placed beyond the arm's reach.

    ## Description
    A single ARX-R5-like arm (position servos with finite gains and torque limits, 90 % gravity
    compensation, 30 ms command latency) grasps a 60 g, 40 mm cube from the table and throws
    it into an open bin (inner 0.22 x 0.22 m, walls 0.07 m high) whose centre lies 0.90 to
    1.00 m in front of the base, beyond the arm's reach (about 0.70 m from the shoulder: the
    bin's near wall is at least 0.79 m away). Nothing can be placed: the cube must leave the
    hand with the right velocity at the right moment. The command latency and the servo lag
    mean that the executed swing trails the commanded one by several centimetres, and the
    gripper opens 30 ms after it is told to, so release timing and a smooth, continuous
    command (no stop before release) decide where the cube lands: the paper's velocity
    continuity under latency. The cube leaves the hand at 1.5 to 1.9 m/s and reaches the bin at
    under 3 m/s, i.e. under 6.5 mm per 480 Hz physics step: less than the bin's 15 mm walls and
    the 40 mm cube, so it cannot tunnel through them. (The servo torque limits cap the swing:
    commanded lines faster than about 3 m/s are not followed.)

    ## Action Space
    As in every EC2C env (extrinsic XYZ roll-pitch-yaw; identity = gripper pointing down,
    fingers along y). Commands outside the workspace are clipped and flagged in
    ``info["command_clipped"]``.

    ## Observation Space
    The cube and the bin as the head camera sees them: its extrinsic error (0.5 degrees, 3 mm
    per axis, per episode) moves the cube and the bin together, plus 1 mm of jitter on positions
    and 9 mm/s on the velocity; the bin's centre is that of its floor. The paper uses
    ``obs_history=9`` for this dynamic task.

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, gripper 20 mm open). The
    cube rests on the table, uniform in ``(0.28, -0.10) +- 0.02`` m with a yaw uniform in
    +-0.3 rad; the bin centre is uniform in ``(0.95, 0.0) +- (bin_range, bin_range)`` m.

    ## Episode End
    Terminated on success: the cube's centre inside the bin's inner footprint and below its rim,
    at rest (speed under 0.05 m/s and 0.5 rad/s), after the arm has held it (``grasped`` is
    sticky for the success: a cube swatted off the table into the bin does not count). A cube
    that has come to rest anywhere else is not a success (the episode runs on until it is
    truncated).

    ## Arguments
    ``object_mass`` (kg, in [0.01, 0.3]) and ``bin_range`` (m, in [0, 0.08]: half-range of the
    bin centre's uniform randomisation along x and y).
    """

    __doc__ += hidden_section(TossTask.hidden)
    __doc__ += version_history(v1="only a held cube lands.")

    #: The Rewards table's value per step of each term (the weights are the task's).
    reward_doc: ClassVar[dict[str, str]] = {
        "reach": "closeness(TCP to the cube, 0.1 m); 1 once the cube has been held",
        "grasp": "1 while the cube is held 1 cm up (both fingers touch it, open at least half "
        "its width)",
        "toward": "once held: closeness(cube to 0.1 m above the bin centre, 0.2 m)",
        "inside": "1 while the cube is inside the bin's footprint below its rim",
        "success": "1 when a thrown cube rests in the bin (the episode then ends)",
    }
    #: The meaning of each ``info["stages"]`` key.
    stage_doc: ClassVar[dict[str, str]] = {
        "grasped": "the cube between both fingers, at least 1 cm above its rest, now",
        "in_bin": "the cube's centre inside the bin's inner footprint, between its floor and "
        "its rim",
        "resting": "the cube slower than 0.05 m/s and 0.5 rad/s, wherever it is",
        "landed": "in the bin and resting, after the arm has held it (``is_success``)",
    }

    task_class: ClassVar[type[TossTask]] = TossTask
    task: TossTask
