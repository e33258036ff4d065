"""Two-prong plug insertion, clear and blind (the paper's Plug (Clear) / Plug (Blind)).

The compiled hooks are ``rust/tasks/plug.rs``. The record's params: ``socket_yaw``, ``yaw_cs``
(its cosine and sine), ``blind_error`` (PlugBlind's hole error, m), ``hole_xyz`` (2 x 3, the
holes' tops, m), ``hole_centre`` (m); live: ``tip_height`` (the lowest prong tip above the
faceplate, m). The evaluation measures ``depth_0`` and ``depth_1``, each prong tip's depth
below its hole's top (0 outside it; the better of the two prong-to-hole pairings).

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
    from ec2c_gym.robot.arm import Arm

#: Nominal socket and holder positions (m, base frame) before randomisation.
SOCKET_XY = np.array([0.32, -0.08])
HOLDER_XY = np.array([0.28, 0.10])
#: Half-range (m) of the holder's randomisation.
HOLDER_RANGE = 0.02
#: Height of the plug's centre when it rests in its holder (m).
PLUG_REST_Z = 0.042
#: Faceplate top height (m) and half-width of a hole (m) in the socket frame.
FACEPLATE_Z = 0.06
HOLE_HALF_WIDTH = 0.0025
#: Prong tips must be this far below the faceplate top for success (m); full insertion is 16 mm.
INSERT_DEPTH = 0.012
#: The plug's width across the fingers (m).
PLUG_WIDTH_M = 0.018
#: Half-width and half-length (m) of a prong (4 mm square, 16 mm long), as the MJCF's boxes.
PRONG_HALF_WIDTH, PRONG_HALF_LENGTH = 0.002, 0.008
#: The largest ``prong_chamfer`` (m): a 45-degree chamfer this long leaves a 0.8 mm square tip.
#: The default, 1 mm, is a pin's rounded tip (about a quarter of its 4 mm width), and the
#: smallest of the pilot's 0, 0.5, 1 and 1.5 mm at which the observation-only chunked planner
#: inserted as the privileged one (docs/results.md, "A lead-in on the prongs").
MAX_PRONG_CHAMFER = 0.0016
#: Height (m) of the TCP above the plug's centre in the grasp the operators use.
GRASP_OFFSET_M = 0.011
#: Lift (m) of the plug above its rest height at which the reward's lift term is full.
LIFT_FULL_M = 0.05
#: The TCP's vertical contact force as an observer infers it from the servo's offset (N per m
#: of E_z - C_z, and N): a least-squares fit of ``info["tcp_wrench"][2]`` on the mismatch over
#: every tick of PlugBlindOperator's episodes, seeds 0-4 (residual 1.6 N: the mismatch of the
#: slow insertion is mostly the servo's lag, so a press on the faceplate hardly shows in it).
FORCE_LAW = (81.9, 0.07)


#: The plug tasks' hidden contact parameters (:mod:`ec2c_gym.tasks.hidden`): the ranges at
#: ``contact_variation`` 1 and why. Both decide how hard the prongs must be pushed to go in.
HIDDEN = (
    Hidden(
        "insertion_friction", "geom_friction",
        ("prong_neg_x", "prong_pos_x", "socket_floor", "socket_side_neg_y", "socket_side_pos_y",
         "socket_divider", "socket_end_neg_x", "socket_end_pos_x"),
        "scale", -0.33, 0.33,
        reason="Plated prongs in a plastic socket: finish, wear and dust give a sliding friction "
        "of about 0.2 to 0.4, which sets the push a sliding-in needs and when a graze jams.",
    ),
    Hidden(
        "plug_mass", "body_mass", ("plug",), "scale", -0.25, 0.25,
        reason="Plugs of one shape weigh 30 to 50 g (contacts, strain relief, the cable's pull); "
        "nothing in the image tells them apart, and the weight loads the servo while carried.",
    ),
)  # fmt: skip


def prong_vertices(chamfer: float) -> np.ndarray:
    """The 12 vertices (m, the prong's frame: its axis along z, the tip at -z) of a prong whose
    tip is chamfered at 45 degrees over ``chamfer``: a convex hull, as MuJoCo collides it."""
    h, half = PRONG_HALF_WIDTH, PRONG_HALF_LENGTH
    rings = ((half, h), (-half + chamfer, h), (-half, h - chamfer))
    return np.array(
        [(sx * w, sy * w, z) for z, w in rings for sx in (-1.0, 1.0) for sy in (-1.0, 1.0)]
    )


#: How far above the occlusion's edge (m) PlugBlind's observer must believe the prong tips to
#: keep a hole estimate as clearly seen: the plug's estimate is off by up to a few mm, and one
#: occluded estimate kept would carry the blind error into every later plan.
CLEAR_MARGIN_M = 0.005


class PlugTask(Task):
    """Grasp the plug from its holder and insert both prongs (see :class:`PlugEnv`)."""

    kind: ClassVar[str] = "plug"
    xml_file: ClassVar[str] = "tasks/plug_clear.xml"
    task_state_layout: ClassVar[tuple[tuple[str, int], ...]] = (
        ("plug_position", 3),
        ("plug_quaternion", 4),
        ("hole_centre", 3),
        ("socket_yaw", 1),
        ("tcp", 3),
    )
    #: The wrist camera looks down at the plug, its prongs and the socket's holes together from a
    #: few centimetres: plug position and quaternion, hole centre (PlugBlind's occlusion error
    #: added before the camera's), socket yaw (an angle about the world z, from the hole marker);
    #: then the gripper's fingertips, in the image's lower edge (its TCP).
    state_kinds: ClassVar[str] = "wrist:pppqqqqpppzhhh"
    hidden: ClassVar[tuple[Hidden, ...]] = HIDDEN
    force_law: ClassVar[tuple[float, float] | None] = FORCE_LAW
    stage_names: ClassVar[tuple[str, ...]] = ("grasped", "aligned", "inserted")
    episode_s: ClassVar[float] = 15.0
    reward_weights: ClassVar[dict[str, float]] = {
        "reach": 1.0,
        "grasp": 1.0,
        "lift": 1.0,
        "align": 2.0,
        "insert": 5.0,
        "success": 10.0,
    }
    blind: ClassVar[bool] = False
    #: Magnitude range (m) of PlugBlind's per-episode hole-position error.
    blind_error_m: ClassVar[tuple[float, float]] = (0.002, 0.004)
    #: Distance (m) of a prong tip above the faceplate within which PlugBlind's error applies.
    blind_radius_m: ClassVar[float] = 0.02

    def __init__(
        self,
        *,
        plug_mass: float = 0.04,
        socket_range: float = 0.03,
        socket_yaw_range=0.35,
        prong_chamfer: float = 0.001,
    ) -> None:
        self.plug_mass = check_range("plug_mass", plug_mass, 0.005, 0.5, "kg")
        self.socket_range = check_range("socket_range", socket_range, 0.0, 0.06, "m")
        self.socket_yaw_range = check_range("socket_yaw_range", socket_yaw_range, 0.0, 0.8, "rad")
        self.prong_chamfer = check_range(
            "prong_chamfer", prong_chamfer, 0.0, MAX_PRONG_CHAMFER, "m"
        )

    def load_model(self) -> mujoco.MjModel:
        """The scene, its prongs tapered at the tip by ``prong_chamfer`` (a lead-in: a tip
        that lands on a hole's rim within the chamfer slides in where a flat one stops)."""
        if self.prong_chamfer == 0.0:
            return super().load_model()
        spec = mujoco.MjSpec.from_file(str(self.model_path()))
        mesh = spec.add_mesh()
        mesh.name = "prong_chamfered"
        mesh.uservert = prong_vertices(self.prong_chamfer).ravel().tolist()
        for name in ("prong_neg_x", "prong_pos_x"):
            geom = spec.geom(name)
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = mesh.name
        return spec.compile()

    def static_masses(self) -> dict[str, float]:
        return {"plug": self.plug_mass}

    def resolve(self, model: mujoco.MjModel, arms: list[Arm]) -> None:
        self.socket_mocap = int(model.body("socket").mocapid[0])
        self.holder_mocap = int(model.body("plug_holder").mocapid[0])
        self.plug_qpos, _ = free_joint_slices(model, "plug_free")
        self.plug_body = int(model.body("plug").id)
        ids = [model.site("prong_tip_neg_x").id, model.site("prong_tip_pos_x").id]
        self.tips = slice(ids[0], ids[0] + 2) if ids[1] == ids[0] + 1 else np.array(ids)
        self.tip_ids = [int(i) for i in ids]
        self.holes = np.array([model.site("hole_neg_x").id, model.site("hole_pos_x").id])
        # The holes in the socket's frame, to place a believed socket under believed holes.
        self.hole_local = model.site_pos[self.holes].copy()
        # The prong tips in the plug's frame, for the tips of an estimated pose.
        self.tip_local = model.site_pos[ids].copy()
        self.plug_qvel = free_joint_slices(model, "plug_free")[1]
        self.touch = sensor_adrs(model, "plug_touch_left", "plug_touch_right")
        self.tcp = int(arms[0].tcp_site)
        self.arm = arms[0]

    def hooks_config(self) -> dict[str, Any]:
        return {
            **grip_config(self.arm, self.touch, self.tcp, PLUG_WIDTH_M),
            "plug_qpos": self.plug_qpos.start,
            "plug_body": self.plug_body,
            "tips": self.tip_ids,
            "blind": float(self.blind),
            "blind_radius": self.blind_radius_m,
            "rest_z": PLUG_REST_Z,
            "hole_half_width": HOLE_HALF_WIDTH,
            "insert_depth": INSERT_DEPTH,
            "grasp_offset": GRASP_OFFSET_M,
            "lift_full": LIFT_FULL_M,
        }

    def reset(
        self, data: mujoco.MjData, rng: np.random.Generator, options: dict[str, Any]
    ) -> TaskRecord:
        socket = SOCKET_XY + rng.uniform(-self.socket_range, self.socket_range, 2)
        holder = HOLDER_XY + rng.uniform(-HOLDER_RANGE, HOLDER_RANGE, 2)
        data.mocap_pos[self.socket_mocap, :2] = socket
        data.mocap_pos[self.holder_mocap, :2] = holder
        data.qpos[self.plug_qpos] = (holder[0], holder[1], PLUG_REST_Z, 1.0, 0.0, 0.0, 0.0)
        angle = rng.uniform(-np.pi, np.pi)
        error = rng.uniform(*self.blind_error_m) * np.array([np.cos(angle), np.sin(angle), 0.0])
        yaw = float(rng.uniform(-self.socket_yaw_range, self.socket_yaw_range))
        half = 0.5 * yaw
        data.mocap_quat[self.socket_mocap] = (math.cos(half), 0.0, 0.0, math.sin(half))
        return self.new_record(
            socket_yaw=yaw, yaw_cs=(math.cos(yaw), math.sin(yaw)), blind_error=error
        )

    def after_forward(self, data: mujoco.MjData, record: TaskRecord) -> None:
        # The socket is fixed during an episode: its hole positions are read once.
        holes = data.site_xpos[self.holes]
        record.hole_xyz = holes
        record.hole_centre = holes.mean(axis=0)

    def believe(
        self, model: mujoco.MjModel, data: mujoco.MjData, record: TaskRecord, seen: Observed
    ) -> None:
        """The plug at its estimate (at rest: no velocity is estimated), the socket under the
        estimated hole centre at the estimated yaw, the record's holes from them. The holder is
        not in the task state: unchanged.

        PlugBlind's observer keeps the last hole estimate it saw clear of the occlusion (the
        estimated prong tips at least :data:`CLEAR_MARGIN_M` more than ``blind_radius_m`` above
        it; ``seen.kept["clear_holes"]``). Below that height (the occlusion and its margin) it
        puts the socket under the kept estimate and takes the difference from the current one
        as the blind error (its world's own view then shows what the observation shows; in the
        margin the difference is the jitter's); with nothing kept, under the current estimate
        with no error."""
        s, slot = seen.task_state, self.state_slices
        data.qpos[self.plug_qpos] = pose(s)
        data.qvel[self.plug_qvel] = 0.0
        yaw, centre = float(s[slot["socket_yaw"]][0]), s[slot["hole_centre"]]
        error = np.zeros(3)
        if self.blind:
            kept = seen.kept.get("clear_holes")
            if self.holes_clear(s):
                seen.kept["clear_holes"] = centre.copy()
            elif kept is not None:
                error[:2] = centre[:2] - kept[:2]
                centre = kept.copy()
        cs = np.array([math.cos(yaw), math.sin(yaw)])
        rot = np.array([[cs[0], -cs[1]], [cs[1], cs[0]]])
        socket_xy = centre[:2] - rot @ self.hole_local[:, :2].mean(axis=0)
        data.mocap_pos[self.socket_mocap, :2] = socket_xy
        data.mocap_quat[self.socket_mocap] = (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))
        holes = self.hole_local.copy()
        holes[:, :2] = socket_xy + self.hole_local[:, :2] @ rot.T
        holes[:, 2] += data.mocap_pos[self.socket_mocap, 2]
        record.socket_yaw, record.yaw_cs, record.blind_error = yaw, cs, error
        record.hole_xyz, record.hole_centre = holes, centre

    def holes_clear(self, task_state: np.ndarray) -> bool:
        """Whether ``task_state`` shows the holes clear of the occlusion: the estimated prong
        tips at least :data:`CLEAR_MARGIN_M` more than ``blind_radius_m`` above the hole
        estimate (PlugBlind's observer keeps the estimate of such a frame)."""
        centre = task_state[self.state_slices["hole_centre"]]
        height = self.prong_tips_at(pose(task_state))[:, 2].min() - centre[2]
        return bool(height >= self.blind_radius_m + CLEAR_MARGIN_M)

    @property
    def kept_width(self) -> int:
        return 3 if self.blind else 0

    def keep(self, task_state: np.ndarray, kept: np.ndarray | None) -> np.ndarray:
        """PlugBlind: the hole centre estimate of the latest frame that showed the holes clear
        (:meth:`holes_clear`), the rule :meth:`believe` keeps ``clear_holes`` by; the current
        estimate at the first tick and while the holes are clear."""
        if not self.blind:
            return super().keep(task_state, kept)
        if kept is None or self.holes_clear(task_state):
            return np.array(task_state[self.state_slices["hole_centre"]], dtype=np.float64)
        return kept

    # ------------------------------------------------------------------ accessors
    def plug_pose(self, data: SimData) -> np.ndarray:
        """True position (3) and quaternion (4) of the plug."""
        return data.qpos[self.plug_qpos].copy()

    def hole_centre(self, record: TaskRecord) -> np.ndarray:
        """True centre of the two holes at faceplate height (m, base frame)."""
        return record.hole_centre.copy()

    def socket_yaw(self, record: TaskRecord) -> float:
        """The socket's yaw this episode (rad, true value)."""
        return float(record.socket_yaw)

    def prong_tips(self, data: SimData) -> np.ndarray:
        """Positions (2, 3) of the two prong tips (m)."""
        return data.site_xpos[self.tips]

    def prong_tips_at(self, plug_pose: np.ndarray) -> np.ndarray:
        """Positions (2, 3) of the prong tips (m) of the plug at ``plug_pose`` (position 3, unit
        quaternion 4: an estimate, for instance)."""
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, np.asarray(plug_pose[3:7], dtype=np.float64))
        return plug_pose[:3] + self.tip_local @ rot.reshape(3, 3).T

    def insertion_depths(self, data: SimData, record: TaskRecord) -> tuple[float, float]:
        """Depth (m) below the faceplate top of each prong tip inside its hole (0 outside)."""
        m = self.evaluate(data, record).measures
        return m["depth_0"], m["depth_1"]

    def episode_params(self, record: TaskRecord) -> dict[str, Any]:
        return {"plug_mass": self.plug_mass}


class PlugBlindTask(PlugTask):
    xml_file: ClassVar[str] = "tasks/plug_blind.xml"
    blind: ClassVar[bool] = True


# ---------------------------------------------------------------------- the env
@documented
class PlugEnv(EC2CEnv):
    """Grasp a two-prong plug from its holder and insert it into a tight socket.

    ## Description
    A single ARX-R5-like arm (position servos with finite gains, 90 % gravity compensation and
    30 ms command latency by default) must pick a 40 g plug out of a holder on the table and
    insert both of its 4 mm square prongs into the 5 mm square holes of a socket faceplate
    (0.5 mm clearance per side; the prongs' tips are chamfered over 1 mm, a lead-in). The plug
    only stays in the fingers if the gripper is commanded narrower than the plug (the clamping
    force comes from that offset), and the prongs only go in if the command is pushed beyond
    the socket floor: the paper's force-producing command offsets. ``EC2C-PlugBlind`` gives the
    plug a wide flange that covers the holes near the faceplate, and from then on the
    task-state's hole position is off by a few millimetres.

    ## Action Space
    Roll-pitch-yaw is extrinsic XYZ; the identity orientation points the gripper straight down
    with the fingers opening along y. Commands outside the workspace
    (``ec2c_gym.robot.constants.WORKSPACE_LOW/HIGH``) are clipped and flagged in
    ``info["command_clipped"]``. Non-finite or wrongly shaped actions raise ``ValueError``.

    ## Observation Space
    The task state is what the wrist camera sees: its hand-eye calibration error (0.3 degrees,
    1 mm per axis, per episode) moves the plug and the holes together, so their relative
    position is as good as the 0.3 mm jitter; in PlugBlind the hole centre carries a further
    per-episode error of 2-4 mm once a prong tip is within 2 cm of the faceplate.

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, pointing down, gripper
    20 mm open). Socket centre uniform in ``(0.32, -0.08) +- socket_range`` (m) and its yaw in
    ``+- socket_yaw_range`` (rad, the holes turn with it); holder and plug
    uniform in ``(0.28, 0.10) +- 0.02`` m.

    ## Episode End
    Terminated on success: both prong tips at least 12 mm below the faceplate top and inside
    their holes.

    ## Arguments
    ``plug_mass`` (kg), ``socket_range`` (m), ``socket_yaw_range`` (rad) and ``prong_chamfer``
    (m, up to 0.0016; 0 is v7's flat-ended prongs): a 45-degree chamfer at each prong's tip, a
    lead-in that lets a tip slide in from up to about 0.5 mm plus the chamfer off its hole.
    """

    __doc__ += hidden_section(PlugTask.hidden)
    __doc__ += version_history(
        v8="the prongs' tips are chamfered at 45 degrees over 1 mm (``prong_chamfer``; 0 gives "
        "v7's flat-ended prongs), the lead-in of real pins' rounded tips: a tip that arrives up "
        "to about 1.5 mm off its hole per axis slides in where a flat one stopped at 0.5 mm. "
        "Scenes, observations, rewards and the operators are as in v7."
    )

    #: The Rewards table's value per step of each term (the weights are the task's).
    reward_doc: ClassVar[dict[str, str]] = {
        "reach": "closeness(TCP to the plug's grasp point, 0.1 m)",
        "grasp": "1 while the plug is held (both fingers touch it, open at least half its width)",
        "lift": "while held: the plug's lift above its rest, / 5 cm, up to 1",
        "align": "while held: closeness(prong-tip centre to 2 mm above the holes, 2 cm)",
        "insert": "insertion depth of the shallower prong / 12 mm, up to 1",
        "success": "1 when inserted (the episode then ends)",
    }
    #: The meaning of each ``info["stages"]`` key.
    stage_doc: ClassVar[dict[str, str]] = {
        "grasped": "the plug between both fingers, at least 1 cm above its rest (or inserted)",
        "aligned": "the prong tips' centre within 2.5 mm of the holes' centre across the "
        "faceplate, both tips less than 5 mm above it (or inserted)",
        "inserted": "both prong tips at least 12 mm deep in their holes (``is_success``)",
    }

    task_class: ClassVar[type[PlugTask]] = PlugTask
    task: PlugTask


@documented
class PlugClearEnv(PlugEnv):
    pass


@documented
class PlugBlindEnv(PlugEnv):
    task_class: ClassVar[type[PlugTask]] = PlugBlindTask
