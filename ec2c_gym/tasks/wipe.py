"""Surface wiping (the paper's Surface Wiping): erase ink from an unsecured microwave body.

The compiled hooks are ``rust/tasks/wipe.rs``, erasing included. The record's params: ``marks``
(one flag per ink cell), ``n_marks``, ``start`` (the body's x, y at the reset, m); live:
``remaining`` (one flag per cell), ``n_left``, ``centroid`` (of the remaining cells in the
body's frame, m), ``prev_pad`` / ``has_prev``, ``pushed`` (sticky), ``press_ticks``, and this
tick's ``pressing``, ``normal_force`` (N), ``flat``, ``shift`` (m), ``pad_uv`` (m) and
``pad_height`` (m).

The env class (its Gymnasium docstring's prose, reward and stage descriptions, Version
History) follows the task at the end of the module: :func:`~ec2c_gym.envs.docstrings.documented`
writes the rest of its docstring from the task.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

import mujoco
import numpy as np

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.docstrings import documented
from ec2c_gym.envs.versions import version_history
from ec2c_gym.robot.checks import check_range
from ec2c_gym.robot.config import CONTROL_DT_S
from ec2c_gym.tasks.base import SimData, Task, TaskRecord, free_joint_slices
from ec2c_gym.tasks.hidden import Hidden, hidden_section
from ec2c_gym.tasks.observed import Observed, felt_force, pose

if TYPE_CHECKING:
    from ec2c_gym.robot.arm import Arm

#: Nominal microwave position (m, base frame) and the half-ranges of its randomisation (m, rad).
MICROWAVE_XY = np.array([0.37, 0.0])
MICROWAVE_RANGE = np.array([0.015, 0.03])
MICROWAVE_YAW_RANGE = 0.15
#: Height of the microwave's top above its base frame, i.e. above the table (m).
TOP_Z = 0.125
#: Half sizes (m) of the wiper pad's face, along the wiper's x and y axes.
PAD_HALF = (0.02, 0.025)
#: Distance (m) from the TCP down to the pad's face.
PAD_DROP = 0.046
#: Ink patch: 6 x 8 cells of 15 mm; centre and half sizes (m) in the microwave's frame.
CELL_PITCH = 0.015
PATCH_CENTRE = (-0.03, 0.0)
PATCH_HALF = (0.045, 0.06)
#: A cell is erased only under a sustained wipe as a person makes one: the pad has pressed flat on
#: the top with a normal force between ERASE_FORCE_N and ERASE_FORCE_MAX_N (N; a firm wipe, not a
#: strike) for at least ERASE_HOLD_S (s) without a break, and slides over the cell between
#: SLIDE_SPEED and SLIDE_SPEED_MAX (m/s, relative to the top: 1 to 50 cm/s, not a swipe).
ERASE_FORCE_N = 10.0
ERASE_FORCE_MAX_N = 60.0
ERASE_HOLD_S = 0.1
SLIDE_SPEED = 0.01
SLIDE_SPEED_MAX = 0.5
#: ... with the pad's face flat on the top: tilted by at most this much (rad, 20 degrees).
PAD_TILT_MAX_RAD = math.radians(20.0)
#: ERASE_HOLD_S in control ticks.
ERASE_HOLD_TICKS = round(ERASE_HOLD_S / CONTROL_DT_S)
#: Where the episode starts: the TCP in front of and above the microwave, pointing down (m).
READY_TCP = (0.20, 0.0, 0.23)
#: The body counts as pushed away (failure, terminated) beyond this displacement (m).
PUSH_LIMIT_M = 0.03
#: The pad's normal force as an observer infers it from the servo's offset (N per m of E_z - C_z,
#: and N): a least-squares fit of the true pad force on the mismatch over every tick of the
#: privileged operator's episodes, seeds 0-4 (residual 2.5 N; while wiping 14.0 N true, 13.6 N
#: inferred).
PAD_FORCE_LAW = (1362.5, 1.90)
#: Where an observer feels its pad meet the top: on a frame whose felt force (the law above) is
#: at least FELT_CONTACT_N (free air and the first touch read 3-8 N), the TCP stands
#: CONTACT_GAP_M above the top with the nominal pad (m; the privileged operator at 60 Hz, seeds
#: 900,000-900,009, contact_variation 0: the median over the felt 9-18 N bands, 46.2-47.0 mm),
#: so the difference from it is a sample of the pad's hidden drop (p10-p90 about +-0.7 mm).
FELT_CONTACT_N = 9.0
CONTACT_GAP_M = 0.0466


#: Wipe's hidden contact parameters (:mod:`ec2c_gym.tasks.hidden`): the ranges at
#: ``contact_variation`` 1 and why. The force that erases depends on all four; the command depth
#: that makes it on the first two and on the servo's gain.
HIDDEN = (
    Hidden(
        "pad_drop", "geom_pos", ("wiper_pad",), "offset", -0.003, 0.003, column=2, unit="m",
        reason="Where the fingers close on the handle and how far the sponge has worn move the "
        "pad's face +-3 mm along the tool: the contact height against the TCP, which no camera "
        "resolves to millimetres.",
    ),
    Hidden(
        "pad_softness", "geom_solref", ("wiper_pad",), "scale", 0.0, 0.5, column=0,
        reason="A sponge's compliance varies several-fold with wear and moisture. The nominal pad "
        "is as stiff as the solver resolves at this timestep (shorter time constants are "
        "clamped), so the range only softens it: up to 1.5x the time constant, 2.25x less stiff.",
    ),
    Hidden(
        "pad_friction", "geom_friction", ("wiper_pad",), "scale", -0.25, 0.25,
        reason="A dry or damp sponge on a clean or greasy top: +-25 % of the sliding friction, "
        "which sets the drag on the body while wiping.",
    ),
    Hidden(
        "feet_friction", "geom_friction",
        tuple(f"microwave_foot_{i}" for i in range(1, 5)), "scale", -0.25, 0.25,
        reason="The table's surface and the feet's rubber: +-25 % of the friction that decides "
        "how hard a drag slides the unsecured body.",
    ),
)  # fmt: skip


class WipeTask(Task):
    """Erase the ink from the top of the free microwave body with the held wiper."""

    kind: ClassVar[str] = "wipe"
    xml_file: ClassVar[str] = "tasks/wipe.xml"
    task_state_layout: ClassVar[tuple[tuple[str, int], ...]] = (
        ("body_position", 3),
        ("body_quaternion", 4),
        ("ink_centroid", 2),
        ("ink_remaining", 1),
        ("tcp", 3),
    )
    #: The head camera sees the body's pose and the ink on its top (the remaining ink's centroid,
    #: x and y of a point at the top's height); the fraction remaining is a count of cells: exact.
    #: Then the gripper as the head camera sees it (its TCP).
    state_kinds: ClassVar[str] = "head:pppqqqqssxhhh"
    hidden: ClassVar[tuple[Hidden, ...]] = HIDDEN
    force_law: ClassVar[tuple[float, float] | None] = PAD_FORCE_LAW
    stage_names: ClassVar[tuple[str, ...]] = ("pressing", "effective", "strict", "pushed_away")
    episode_s: ClassVar[float] = 25.0
    reward_weights: ClassVar[dict[str, float]] = {
        "reach": 1.0,
        "press": 1.0,
        "erase": 5.0,
        "shift": -2.0,
        "success": 10.0,
    }

    def __init__(
        self,
        *,
        microwave_mass: float = 3.5,
        wiper_mass: float = 0.1,
        erase_force: float = ERASE_FORCE_N,
    ) -> None:
        self.microwave_mass = check_range("microwave_mass", microwave_mass, 1.0, 10.0, "kg")
        self.wiper_mass = check_range("wiper_mass", wiper_mass, 0.02, 0.5, "kg")
        # The lower erase threshold is a modelling choice (just above the gravity sag's 3-9 N),
        # so it is a keyword that the studies sweep rather than a fixed constant.
        self.erase_force = check_range("erase_force", erase_force, 2.0, 30.0, "N")

    def static_masses(self) -> dict[str, float]:
        return {"microwave_body": self.microwave_mass, "wiper": self.wiper_mass}

    def resolve(self, model: mujoco.MjModel, arms: list[Arm]) -> None:
        self.mw_body = int(model.body("microwave_body").id)
        self.mw_qpos, _ = free_joint_slices(model, "microwave_free")
        self.wiper_qpos, self.wiper_qvel = free_joint_slices(model, "wiper_free")
        self.pad = int(model.geom("wiper_pad").id)
        self.pad_adr = int(model.sensor("wipe_pad_contact").adr[0])
        arm = self.arm = arms[0]
        home = model.key("home").qpos[arm.qpos_adr]
        solution = arm.kinematics.ik(np.array([*READY_TCP, 0.0, 0.0, 0.0]), home)
        q, ok = solution.q, solution.converged
        if not ok:  # pragma: no cover - a fixed, reachable pose
            raise RuntimeError("wipe: the ready pose is unreachable")
        self.ready_q = q
        # The wiper's world pose in the ready configuration: fixed, so computed once.
        scratch = mujoco.MjData(model)
        scratch.qpos[arm.qpos_adr] = q
        mujoco.mj_kinematics(model, scratch)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, scratch.site_xmat[arm.tcp_site])
        self.wiper_ready = np.concatenate((scratch.site_xpos[arm.tcp_site], quat))
        names = [model.geom(i).name for i in range(model.ngeom)]
        self.ink = np.array([i for i, n in enumerate(names) if n.startswith("ink_cell")])
        self.cell_x = model.geom_pos[self.ink, 0].copy()
        self.cell_y = model.geom_pos[self.ink, 1].copy()

    def hooks_config(self) -> dict[str, Any]:
        return {
            "body": self.mw_body,
            "body_qpos": self.mw_qpos.start,
            "pad": self.pad,
            "pad_sensor": self.pad_adr,
            "cell_x": self.cell_x.tolist(),
            "cell_y": self.cell_y.tolist(),
            "pad_half": PAD_HALF,
            "flat_cos": math.cos(PAD_TILT_MAX_RAD),
            "erase_force": self.erase_force,
            "erase_force_max": ERASE_FORCE_MAX_N,
            "hold_ticks": ERASE_HOLD_TICKS,
            "slide_min_step": SLIDE_SPEED * CONTROL_DT_S,
            "slide_max_step": SLIDE_SPEED_MAX * CONTROL_DT_S,
            "push_limit": PUSH_LIMIT_M,
            "top_z": TOP_Z,
            "patch_centre": PATCH_CENTRE,
        }

    def reset(
        self, data: mujoco.MjData, rng: np.random.Generator, options: dict[str, Any]
    ) -> TaskRecord:
        xy = MICROWAVE_XY + rng.uniform(-MICROWAVE_RANGE, MICROWAVE_RANGE)
        yaw = rng.uniform(-MICROWAVE_YAW_RANGE, MICROWAVE_YAW_RANGE)
        data.qpos[self.mw_qpos] = (
            xy[0],
            xy[1],
            0.0,
            math.cos(yaw / 2),
            0.0,
            0.0,
            math.sin(yaw / 2),
        )
        # The arm starts in front of and above the microwave (the home pose's wiper would be
        # inside the body), holding the wiper at the TCP's pose in that configuration.
        data.qpos[self.arm.qpos_adr] = self.ready_q
        data.ctrl[self.arm.arm_actuators] = self.ready_q
        data.qpos[self.wiper_qpos] = self.wiper_ready
        data.qvel[self.wiper_qvel] = 0.0
        # Ink: 2-4 round blots over the patch.
        marks = np.zeros(len(self.ink), dtype=bool)
        while marks.sum() < 4:
            for _ in range(rng.integers(2, 5)):
                cx = PATCH_CENTRE[0] + rng.uniform(-PATCH_HALF[0], PATCH_HALF[0])
                cy = PATCH_CENTRE[1] + rng.uniform(-PATCH_HALF[1], PATCH_HALF[1])
                r = rng.uniform(0.015, 0.03)
                marks |= (self.cell_x - cx) ** 2 + (self.cell_y - cy) ** 2 < r * r
        n = int(marks.sum())
        record = self.new_record(marks=marks, n_marks=n)
        # The live fields start where the ink is; the reset's first update takes it from here.
        record.remaining, record.n_left = marks, n
        return record

    def after_forward(self, data: mujoco.MjData, record: TaskRecord) -> None:
        record.start = data.xpos[self.mw_body, :2]

    def apply_visuals(self, model: mujoco.MjModel, record: TaskRecord) -> None:
        """Show the remaining ink (the cells' alpha) before rendering."""
        model.geom_rgba[self.ink, 3] = record.remaining.astype(float)

    def believe(
        self, model: mujoco.MjModel, data: mujoco.MjData, record: TaskRecord, seen: Observed
    ) -> None:
        """The body upright on the table at its estimated place and yaw; the ink as the task
        state shows it: the remaining fraction of all cells nearest the remaining ink's centroid
        (the marks' layout is not in it); the start where the first observation saw the body;
        the pad's force from the servo's offset (:data:`PAD_FORCE_LAW`). A frame that feels
        the pad pressing (:data:`FELT_CONTACT_N`) adds a sample of the pad's drop to
        ``seen.kept["pad_drop"]`` (:data:`CONTACT_GAP_M` less the TCP's height above the
        believed top; :meth:`believed_hidden`)."""
        s, slot = seen.task_state, self.state_slices
        # The body stands on the table: an observer keeps its estimated place and yaw, not the
        # camera's tilt and height (a 2-degree tilt error moves the top's far edge by 6 mm).
        body = pose(s)
        yaw = 2.0 * math.atan2(body[6], body[3])
        body[2:] = (0.0, math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))
        data.qpos[self.mw_qpos] = body
        dx, dy = s[slot["ink_centroid"]] - body[:2]
        u = math.cos(yaw) * dx + math.sin(yaw) * dy
        v = -math.sin(yaw) * dx + math.cos(yaw) * dy
        n = len(self.ink)
        left = round(float(s[slot["ink_remaining"]][0]) * n)
        nearest = np.argsort((self.cell_x - u) ** 2 + (self.cell_y - v) ** 2)[:left]
        cells = np.zeros(n, dtype=bool)
        cells[nearest] = True
        record.marks, record.remaining, record.n_marks, record.n_left = cells, cells, n, left
        record.start = seen.first_state[slot["body_position"]][:2]
        force = felt_force(seen, PAD_FORCE_LAW)  # what the pad sensor would read
        data.sensordata[self.pad_adr + 1 : self.pad_adr + 4] = (0.0, 0.0, -force)
        if force >= FELT_CONTACT_N:
            height = float(seen.execution[-1, 2]) - TOP_Z  # the body stands on the table
            samples = seen.kept.get("pad_drop", np.empty(0))
            seen.kept["pad_drop"] = np.append(samples, CONTACT_GAP_M - height)

    def believed_hidden(self, seen: Observed) -> dict[str, float]:
        """The pad's drop as the observer has felt it: the median of its samples (none before
        the pad has pressed)."""
        samples = seen.kept.get("pad_drop")
        return {} if samples is None else {"pad_drop": float(np.median(samples))}

    # ------------------------------------------------------------------ accessors
    def fraction_erased(self, record: TaskRecord) -> float:
        """Fraction of the episode's ink cells erased so far."""
        return 1.0 - record.n_left / record.n_marks

    def displacement(self, record: TaskRecord) -> float:
        """Distance (m) the microwave body has moved on the table since the reset."""
        return float(record.shift)

    def body_pose(self, data: SimData) -> np.ndarray:
        """True position (3) and quaternion (4) of the microwave body."""
        return data.qpos[self.mw_qpos].copy()

    def body_rotation(self, data: SimData) -> np.ndarray:
        """Rotation matrix (3, 3) of the microwave body."""
        return data.xmat[self.mw_body].reshape(3, 3).copy()

    def marks(self, record: TaskRecord) -> np.ndarray:
        """Which ink cells were marked at reset (bool, cell order of the MJCF)."""
        return record.marks.copy()

    def remaining(self, record: TaskRecord) -> np.ndarray:
        """Which marked ink cells are still there (bool)."""
        return record.remaining.copy()

    def cell_positions(self, data: SimData) -> np.ndarray:
        """Centres (n, 3) of the ink cells now (m, base frame)."""
        return data.geom_xpos[self.ink].copy()

    def pad_force(self, data: SimData) -> np.ndarray:
        """Net contact force (N, base frame) of the microwave's top on the pad (up = +z)."""
        return -data.sensordata[self.pad_adr + 1 : self.pad_adr + 4]

    def episode_params(self, record: TaskRecord) -> dict[str, Any]:
        return {
            "microwave_mass": self.microwave_mass,
            "wiper_mass": self.wiper_mass,
            "erase_force": self.erase_force,
        }


# ---------------------------------------------------------------------- the env
@documented
class WipeEnv(EC2CEnv):
    """Erase ink marks from the top of an unsecured microwave body with a held wiper.

    ## Description
    A single ARX-R5-like arm holds a wiper (a handle between its fingers and a 40 x 50 mm
    sponge pad 46 mm below the TCP). Ink marks cover part of a 90 x 120 mm patch of the top of a
    compact 3.5 kg microwave body (0.24 x 0.36 x 0.12 m) that stands free on the table (plastic
    feet, friction 0.3: about 10 N sideways, plus 0.3 times any downward push, makes it slide).
    A mark cell (15 mm) is erased only under a sustained wipe: the pad slides over it (between
    1 and 50 cm/s relative to the top, ``SLIDE_SPEED`` / ``SLIDE_SPEED_MAX``) after pressing
    flat on the top (tilted by at most 20 degrees, ``PAD_TILT_MAX_RAD``) with a normal force
    between 10 N (``ERASE_FORCE_N``) and 60 N (``ERASE_FORCE_MAX_N``) for at least 0.1 s without
    a break (``ERASE_HOLD_S``), the force measured from the pad's contact (``wipe_pad_contact``
    sensor, net force along the top's normal). A strike (a brief hit, or pressing harder than a
    person wipes) erases nothing. The lower threshold sits just above what the servo's gravity sag
    alone produces: a pad commanded exactly at the surface presses with about 3 N at rest and
    up to 9 N in stick-slip transients while it slides, and erases nothing. The command must go
    below the surface (the paper's press-then-move strategy) so that the servo's offset
    produces the force: about 1 N per millimetre of vertical mismatch. The pad's friction (0.6)
    drags the body along when the pad presses harder than about 35 N: pushed more than 30 mm,
    the episode fails.

    The wiper is welded to the TCP (a stiff weld constraint created with the scene), not
    grasped: grasping is not what this task tests (Plug and Toss do), and a firmly held sponge
    does not slip or rotate in the hand of the paper's operator. Its 100 g are unknown to the
    servo's gravity compensation, like a payload. The weld carries the pad's load;
    ``info["tcp_wrench"]`` includes the wiper's contacts through the scene's ``tool_contact``
    sensor, and :meth:`pad_force` gives the pad's contact force alone.

    ## Action Space
    As in every EC2C env. The gripper width only moves the fingers (they do not collide with the
    welded wiper).

    ## Observation Space
    The body and the ink as the head camera sees them: its extrinsic error (0.5 degrees, 3 mm
    per axis, per episode) moves both together, plus 1 mm of jitter. The ink's centroid is that
    of the remaining ink, in the base frame (the patch centre once all is erased); the fraction
    of ink remaining is exact. With ``cameras``, the ink cells are visible and erased cells
    vanish.

    ## Starting State
    The arm holding the wiper with the TCP at ``(0.20, 0.0, 0.23)`` m, pointing down, in front of
    and above the microwave (not the ``home`` keyframe, whose wiper would be inside the body;
    the command is initialised there). The microwave body at ``(0.37, 0.0) +- (0.015, 0.03)`` m
    with a yaw uniform in +-0.15 rad; 2 to 4 round ink blots (radius 15 to 30 mm, uniform over
    the patch) mark between 4 and all 48 cells; its top is at z = 0.125 m.

    ## Episode End
    Terminated on strict success (every marked cell erased) or on failure (the body's centre
    moved more than 30 mm on the table: ``info["stages"]["pushed_away"]``).

    ## Stages
    ``is_success`` is ``strict`` and not ``pushed_away``. :meth:`fraction_erased` and
    :meth:`displacement` give the scores.

    ## Arguments
    ``microwave_mass`` (kg, in [1, 10]), ``wiper_mass`` (kg, in [0.02, 0.5]) and
    ``erase_force`` (N, in [2, 30]: the lower erase threshold, swept by the studies).
    """

    __doc__ += hidden_section(WipeTask.hidden)
    __doc__ += version_history(
        v1="Wipe erases only under a sustained wipe (10-60 N, pad flat, for 0.1 s while "
        "sliding at 1-50 cm/s)."
    )

    #: The Rewards table's value per step of each term (the weights are the task's).
    reward_doc: ClassVar[dict[str, str]] = {
        "reach": "closeness(pad centre to the remaining ink's centroid on the top, 0.1 m)",
        "press": "pad flat, at most 60 N: normal force / erase_force, up to 1",
        "erase": "the fraction of the ink erased",
        "shift": "the body's displacement on the table / 30 mm (the failure limit)",
        "success": "1 when all ink is erased with the body in place (the episode then ends)",
    }
    #: The meaning of each ``info["stages"]`` key.
    stage_doc: ClassVar[dict[str, str]] = {
        "pressing": "the pad's normal force at least ``erase_force`` now",
        "effective": "less than 50 % of the ink left",
        "strict": "all the ink erased",
        "pushed_away": "the body's centre moved more than 30 mm on the table (sticky; the "
        "episode fails)",
    }

    task_class: ClassVar[type[WipeTask]] = WipeTask
    task: WipeTask
