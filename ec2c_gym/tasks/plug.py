"""Two-prong plug insertion, clear and blind (the paper's Plug (Clear) / Plug (Blind))."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ec2c_gym.tasks.base import (
    Evaluation,
    Task,
    TaskRecord,
    around,
    both_touching,
    check_range,
    closeness,
    free_joint_slices,
    sensor_adrs,
)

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
#: Height (m) of the TCP above the plug's centre in the grasp the operators use.
GRASP_OFFSET_M = 0.011
#: Lift (m) of the plug above its rest height at which the reward's lift term is full.
LIFT_FULL_M = 0.05


@dataclass
class PlugRecord(TaskRecord):
    socket_yaw: float = 0.0
    yaw_cs: tuple[float, float] = (1.0, 0.0)
    blind_error: np.ndarray = field(default_factory=lambda: np.zeros(3))
    hole_xyz: list = field(default_factory=list)
    hole_centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    #: Lowest prong tip above the faceplate (m), updated every tick.
    tip_height: float = 1.0


class PlugTask(Task):
    """Grasp the plug from its holder and insert both prongs (see :class:`PlugEnv`)."""

    xml_file: ClassVar[str] = "tasks/plug_clear.xml"
    task_state_dim: ClassVar[int] = 11
    state_kinds: ClassVar[str] = "pppqqqqhhha"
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
        self, *, plug_mass: float = 0.04, socket_range: float = 0.03, socket_yaw_range=0.35
    ) -> None:
        self.plug_mass = check_range("plug_mass", plug_mass, 0.005, 0.5, "kg")
        self.socket_range = check_range("socket_range", socket_range, 0.0, 0.06, "m")
        self.socket_yaw_range = check_range("socket_yaw_range", socket_yaw_range, 0.0, 0.8, "rad")

    def static_masses(self) -> dict[str, float]:
        return {"plug": self.plug_mass}

    def bind(self, model: Any, arms: list[Any]) -> None:
        self.socket_mocap = int(model.body("socket").mocapid[0])
        self.holder_mocap = int(model.body("plug_holder").mocapid[0])
        self.plug_qpos, _ = free_joint_slices(model, "plug_free")
        self.plug_body = int(model.body("plug").id)
        ids = [model.site("prong_tip_neg_x").id, model.site("prong_tip_pos_x").id]
        self.tips = slice(ids[0], ids[0] + 2) if ids[1] == ids[0] + 1 else np.array(ids)
        self.holes = np.array([model.site("hole_neg_x").id, model.site("hole_pos_x").id])
        self.touch = sensor_adrs(model, "plug_touch_left", "plug_touch_right")
        self.tcp = int(arms[0].tcp_site)
        self.arm = arms[0]

    def reset(self, data: Any, rng: np.random.Generator, options: dict[str, Any]) -> PlugRecord:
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
        return PlugRecord(socket_yaw=yaw, yaw_cs=(math.cos(yaw), math.sin(yaw)), blind_error=error)

    def after_forward(self, data: Any, record: PlugRecord) -> None:
        # The socket is fixed during an episode: its hole positions are read once.
        holes = data.site_xpos[self.holes]
        record.hole_xyz = holes.tolist()
        record.hole_centre = holes.mean(axis=0)
        record.tip_height = float(data.site_xpos[self.tips][:, 2].min() - record.hole_centre[2])

    def update(self, data: Any, record: PlugRecord) -> None:
        # PlugBlind's task state depends on how close the plug is to the faceplate.
        tips = data.site_xpos[self.tips]
        record.tip_height = float(min(tips[0, 2], tips[1, 2]) - record.hole_xyz[0][2])

    def prong_tips(self, data: Any) -> np.ndarray:
        """Positions (2, 3) of the two prong tips (m)."""
        return data.site_xpos[self.tips]

    def insertion_depths(self, data: Any, record: PlugRecord) -> tuple[float, float]:
        """Depth (m) below the faceplate top of each prong tip inside its hole (0 outside)."""
        return _insertion_depths(data.site_xpos[self.tips].tolist(), record.hole_xyz, record.yaw_cs)

    def evaluate(self, data: Any, record: PlugRecord) -> Evaluation:
        touching = both_touching(data.sensordata, self.touch)
        grasped = touching and data.xpos[self.plug_body, 2] > PLUG_REST_Z + 0.01
        tips = data.site_xpos[self.tips].tolist()
        holes = record.hole_xyz
        depth = min(_insertion_depths(tips, holes, record.yaw_cs))
        inserted = depth >= INSERT_DEPTH
        # Prong-tip centre relative to the hole centre 2 mm above the faceplate.
        dx = 0.5 * (tips[0][0] + tips[1][0] - holes[0][0] - holes[1][0])
        dy = 0.5 * (tips[0][1] + tips[1][1] - holes[0][1] - holes[1][1])
        dz = 0.5 * (tips[0][2] + tips[1][2] - holes[0][2] - holes[1][2]) - 0.002
        height = max(tips[0][2], tips[1][2]) - holes[0][2]
        aligned = inserted or (math.hypot(dx, dy) < HOLE_HALF_WIDTH and height < 0.005)
        px, py, pz = data.xpos[self.plug_body].tolist()
        tx, ty, tz = data.site_xpos[self.tcp].tolist()
        held = float(touching and around(data, self.arm, PLUG_WIDTH_M))
        terms = self.terms(
            reach=closeness(math.dist((tx, ty, tz), (px, py, pz + GRASP_OFFSET_M)), 0.1),
            grasp=held,
            lift=held * min(max(pz - PLUG_REST_Z, 0.0) / LIFT_FULL_M, 1.0),
            align=held * closeness(math.sqrt(dx * dx + dy * dy + dz * dz), 0.02),
            insert=min(max(depth, 0.0) / INSERT_DEPTH, 1.0),
            success=float(inserted),
        )
        stages = self.stages(grasped or inserted, aligned, inserted)
        return Evaluation(stages, inserted, terms)

    def task_state(self, data: Any, record: PlugRecord) -> np.ndarray:
        hole = record.hole_centre
        if self.blind and record.tip_height < self.blind_radius_m:
            hole = hole + record.blind_error
        return np.concatenate((data.qpos[self.plug_qpos], hole, (record.socket_yaw,)))

    def episode_params(self, record: PlugRecord) -> dict[str, Any]:
        return {"plug_mass": self.plug_mass}


class PlugBlindTask(PlugTask):
    xml_file: ClassVar[str] = "tasks/plug_blind.xml"
    blind: ClassVar[bool] = True


def _insertion_depths(tips: list, holes: list, yaw_cs: tuple[float, float]) -> tuple[float, float]:
    """Depth of each tip below its hole's top, 0 outside the hole; the better pairing wins.

    The lateral test is in the socket's frame (the square holes turn with its yaw). The plug is
    symmetric, so the better of the two prong-to-hole pairings is used.
    """
    best = (0.0, 0.0)
    (t0, t1), w, (c, s) = tips, HOLE_HALF_WIDTH, yaw_cs

    def depth(t: list, h: list) -> float:
        dx, dy = t[0] - h[0], t[1] - h[1]
        inside = abs(c * dx + s * dy) < w and abs(c * dy - s * dx) < w
        return h[2] - t[2] if inside else 0.0

    for h0, h1 in ((holes[0], holes[1]), (holes[1], holes[0])):
        d0, d1 = depth(t0, h0), depth(t1, h1)
        if min(d0, d1) > min(best):
            best = (d0, d1)
    return best
