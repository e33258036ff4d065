"""Surface wiping (the paper's Surface Wiping): erase ink from an unsecured microwave body."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import mujoco
import numpy as np

from ec2c_gym.config import CONTROL_DT_S
from ec2c_gym.tasks.base import (
    Evaluation,
    Task,
    TaskRecord,
    check_range,
    closeness,
    free_joint_slices,
)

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


@dataclass
class WipeRecord(TaskRecord):
    marks: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    remaining: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    n_marks: int = 1
    n_left: int = 0
    centroid: tuple[float, float] = PATCH_CENTRE
    start: tuple[float, float] = (0.0, 0.0)
    #: Pad centre in the body's frame at the previous tick (None before the first).
    prev_pad: tuple[float, float] | None = None
    #: Sticky: the body was pushed beyond PUSH_LIMIT_M.
    pushed: bool = False
    #: Consecutive ticks the pad has pressed within the wiping force range.
    press_ticks: int = 0
    #: This tick's measurements, written by update for evaluate.
    pressing: bool = False
    #: The pad's normal force (N) and its flatness on the top this tick.
    normal_force: float = 0.0
    flat: bool = False
    shift: float = 0.0
    pad_uv: tuple[float, float] = (0.0, 0.0)
    #: Height (m) of the pad's centre above the top, in the body's frame.
    pad_height: float = 1.0


class WipeTask(Task):
    """Erase the ink from the top of the free microwave body with the held wiper."""

    xml_file: ClassVar[str] = "tasks/wipe.xml"
    task_state_dim: ClassVar[int] = 10
    state_kinds: ClassVar[str] = "pppqqqqppx"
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

    def bind(self, model: Any, arms: list[Any]) -> None:
        self.mw_body = int(model.body("microwave_body").id)
        self.mw_qpos, _ = free_joint_slices(model, "microwave_free")
        self.wiper_qpos, self.wiper_qvel = free_joint_slices(model, "wiper_free")
        self.pad = int(model.geom("wiper_pad").id)
        self.pad_adr = int(model.sensor("wipe_pad_contact").adr[0])
        arm = self.arm = arms[0]
        home = model.key("home").qpos[arm.qpos_adr]
        q, ok, _, _ = arm.kinematics.ik(np.array([*READY_TCP, 0.0, 0.0, 0.0]), home)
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
        self.cells = np.stack((self.cell_x, self.cell_y))
        self.pad_half = np.array(PAD_HALF)[:, None]
        self.flat_cos = math.cos(PAD_TILT_MAX_RAD)

    def reset(self, data: Any, rng: np.random.Generator, options: dict[str, Any]) -> WipeRecord:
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
        record = WipeRecord(marks=marks, remaining=marks.copy(), n_marks=n, n_left=n)
        record.centroid = self._centroid(record)
        return record

    def after_forward(self, data: Any, record: WipeRecord) -> None:
        record.start = tuple(data.xpos[self.mw_body, :2].tolist())

    def apply_visuals(self, model: Any, record: WipeRecord) -> None:
        """Show the remaining ink (the cells' alpha) before rendering."""
        model.geom_rgba[self.ink, 3] = record.remaining.astype(float)

    # ------------------------------------------------------------------ measurements
    def displacement(self, data: Any, record: WipeRecord) -> float:
        """Distance (m) the microwave body has moved on the table since the reset."""
        x, y = data.xpos[self.mw_body, :2].tolist()
        return math.hypot(x - record.start[0], y - record.start[1])

    def pad_force(self, data: Any) -> np.ndarray:
        """Net contact force (N, base frame) of the microwave's top on the pad (up = +z)."""
        return -data.sensordata[self.pad_adr + 1 : self.pad_adr + 4]

    def _centroid(self, record: WipeRecord) -> tuple[float, float]:
        if not record.n_left:
            return PATCH_CENTRE
        rem = record.remaining
        return float(self.cell_x[rem].mean()), float(self.cell_y[rem].mean())

    def update(self, data: Any, record: WipeRecord) -> None:
        cx, cy, cz = data.xpos[self.mw_body].tolist()
        r = data.xmat[self.mw_body].tolist()
        px, py, pz = data.geom_xpos[self.pad].tolist()
        # Pad centre in the microwave's frame (R^T (p - c)).
        dx, dy, dz = px - cx, py - cy, pz - cz
        u = r[0] * dx + r[3] * dy + r[6] * dz
        v = r[1] * dx + r[4] * dy + r[7] * dz
        record.pad_height = r[2] * dx + r[5] * dy + r[8] * dz - TOP_Z
        adr = self.pad_adr
        found, fx, fy, fz = data.sensordata[adr : adr + 4].tolist()
        # Normal force: the net force along the top's normal (the body's z axis).
        normal = abs(r[2] * fx + r[5] * fy + r[8] * fz) if found else 0.0
        record.pressing = normal >= self.erase_force
        g = data.geom_xmat[self.pad].tolist()
        flat = r[2] * g[2] + r[5] * g[5] + r[8] * g[8] >= self.flat_cos
        record.normal_force, record.flat = normal, flat
        wiping = record.pressing and normal <= ERASE_FORCE_MAX_N and flat
        record.press_ticks = record.press_ticks + 1 if wiping else 0
        prev = record.prev_pad
        record.prev_pad = record.pad_uv = (u, v)
        if record.press_ticks >= ERASE_HOLD_TICKS and record.n_left and prev is not None:
            step = math.hypot(u - prev[0], v - prev[1])
            if SLIDE_SPEED * CONTROL_DT_S <= step <= SLIDE_SPEED_MAX * CONTROL_DT_S:
                self._erase(data, record, u, v)
        record.shift = math.hypot(cx - record.start[0], cy - record.start[1])
        record.pushed = record.pushed or record.shift > PUSH_LIMIT_M

    def _erase(self, data: Any, record: WipeRecord, u: float, v: float) -> None:
        # The pad's x axis in the microwave's frame gives their relative yaw.
        g = data.geom_xmat[self.pad].tolist()
        r = data.xmat[self.mw_body].tolist()
        c = r[0] * g[0] + r[3] * g[3] + r[6] * g[6]
        s = r[1] * g[0] + r[4] * g[3] + r[7] * g[6]
        # Cell centres in the pad's frame, tested against the pad's face in one pass.
        local = np.array(((c, s), (-s, c))) @ (self.cells - np.array(((u,), (v,))))
        hit = (np.abs(local) < self.pad_half).all(axis=0) & record.remaining
        n = int(np.count_nonzero(hit))
        if n:
            record.remaining &= ~hit
            record.n_left -= n
            record.centroid = self._centroid(record)

    def evaluate(self, data: Any, record: WipeRecord) -> Evaluation:
        fraction = 1.0 - record.n_left / record.n_marks
        strict = record.n_left == 0
        success = strict and not record.pushed
        u, v = record.pad_uv
        gu, gv = record.centroid
        force = record.normal_force
        in_band = record.flat and force <= ERASE_FORCE_MAX_N
        terms = self.terms(
            reach=closeness(math.hypot(math.hypot(u - gu, v - gv), record.pad_height), 0.1),
            press=min(force / self.erase_force, 1.0) if in_band else 0.0,
            erase=fraction,
            shift=record.shift / PUSH_LIMIT_M,
            success=float(success),
        )
        stages = self.stages(record.pressing, fraction > 0.5, strict, record.pushed)
        return Evaluation(stages, success, terms, failed=record.pushed)

    def task_state(self, data: Any, record: WipeRecord) -> np.ndarray:
        cx, cy, _ = data.xpos[self.mw_body].tolist()
        r = data.xmat[self.mw_body].tolist()
        gu, gv = record.centroid
        state = np.empty(10)
        state[:7] = data.qpos[self.mw_qpos]
        state[7] = cx + r[0] * gu + r[1] * gv + r[2] * TOP_Z
        state[8] = cy + r[3] * gu + r[4] * gv + r[5] * TOP_Z
        state[9] = record.n_left / record.n_marks
        return state

    def episode_params(self, record: WipeRecord) -> dict[str, Any]:
        return {
            "microwave_mass": self.microwave_mass,
            "wiper_mass": self.wiper_mass,
            "erase_force": self.erase_force,
        }
