"""Bimanual microwave sequence: press the stiff button, place the object inside, close the door."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ec2c_gym.tasks.base import (
    Evaluation,
    Task,
    TaskRecord,
    around,
    check_range,
    closeness,
    free_joint_slices,
    sensor_adrs,
)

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


@dataclass
class MicrowaveRecord(TaskRecord):
    """Sticky stages: each, once reached, stays reached for the episode."""

    opened: bool = False
    grasped: bool = False
    latched_again: bool = False


class MicrowaveTask(Task):
    """Press the button, place the object inside, close the door (two arms)."""

    xml_file: ClassVar[str] = "tasks/microwave.xml"
    arm_prefixes: ClassVar[tuple[str, ...]] = ("left/", "right/")
    task_state_dim: ClassVar[int] = 9
    state_kinds: ClassVar[str] = "pppqqqqxa"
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

    def bind(self, model: Any, arms: list[Any]) -> None:
        self.object_qpos, _ = free_joint_slices(model, "object_free")
        self.object_body = int(model.body("object").id)
        self.button_qpos = int(model.joint("button_slide").qposadr[0])
        self.door_qpos = int(model.joint("door_hinge").qposadr[0])
        self.latch = int(model.equality("door_latch").id)
        self.touch = sensor_adrs(model, "object_touch_left", "object_touch_right")
        self.button_body = int(model.body("button").id)
        # The right arm presses the button and carries the object (the left closes the door).
        self.right = arms[self.arm_prefixes.index("right/")]
        self.right_tcp = int(self.right.tcp_site)

    def reset(
        self, data: Any, rng: np.random.Generator, options: dict[str, Any]
    ) -> MicrowaveRecord:
        xy = OBJECT_XY + rng.uniform(-0.02, 0.02, 2)
        data.qpos[self.object_qpos] = (xy[0], xy[1], OBJECT_REST_Z, 1.0, 0.0, 0.0, 0.0)
        data.eq_active[self.latch] = 1
        return MicrowaveRecord()

    def latched(self, data: Any) -> bool:
        """Whether the door latch currently holds the door shut."""
        return bool(data.eq_active[self.latch])

    def object_inside(self, data: Any) -> bool:
        x, y, z = data.xpos[self.object_body].tolist()
        lo, hi = CAVITY_LOW, CAVITY_HIGH
        return lo[0] < x < hi[0] and lo[1] < y < hi[1] and lo[2] < z < hi[2]

    def update(self, data: Any, record: MicrowaveRecord) -> None:
        qpos = data.qpos
        door = qpos[self.door_qpos]
        # The latch mechanism: the button releases it, a door pushed shut re-engages it.
        if data.eq_active[self.latch]:
            if qpos[self.button_qpos] >= BUTTON_TRIGGER_M and not record.latched_again:
                data.eq_active[self.latch] = 0
        elif record.opened and door < DOOR_LATCH_RAD:
            data.eq_active[self.latch] = 1
            record.latched_again = True
        if door >= DOOR_OPEN_RAD:
            record.opened = True
        left, right = data.sensordata[self.touch].tolist()
        lifted = bool(data.xpos[self.object_body, 2] > OBJECT_REST_Z + 0.02)
        record.grasped = record.grasped or (left > 0 and right > 0 and lifted)

    def evaluate(self, data: Any, record: MicrowaveRecord) -> Evaluation:
        left, right = data.sensordata[self.touch].tolist()
        touched = left > 0 or right > 0
        inside = self.object_inside(data)
        placed = inside and not touched
        opened, grasped, closed = record.opened, record.grasped, record.latched_again
        stages = self.stages(opened, grasped, placed, closed)
        success = opened and grasped and placed and closed
        tcp = data.site_xpos[self.right_tcp].tolist()
        obj = data.xpos[self.object_body].tolist()
        lifted = obj[2] > OBJECT_REST_Z + 0.02
        held = left > 0 and right > 0 and lifted and around(data, self.right, OBJECT_WIDTH_M)
        door = float(data.qpos[self.door_qpos])
        depth = float(data.qpos[self.button_qpos])
        reach_button = closeness(math.dist(tcp, data.xpos[self.button_body].tolist()), 0.1)
        terms = self.terms(
            reach_button=1.0 if opened else reach_button,
            button=1.0 if opened else min(max(depth, 0.0) / BUTTON_TRIGGER_M, 1.0),
            open=float(opened),
            reach_object=1.0 if grasped else closeness(math.dist(tcp, obj), 0.1),
            grasp=float(held),
            carry=float(grasped) * closeness(math.dist(obj, CAVITY_CENTRE), 0.2),
            place=float(placed),
            close=float(opened and inside) * (1.0 - min(door / DOOR_OPEN_RAD, 1.0)),
            closed=float(closed),
            success=float(success),
        )
        return Evaluation(stages, success, terms)

    def task_state(self, data: Any, record: MicrowaveRecord) -> np.ndarray:
        state = np.empty(9)
        state[:7] = data.qpos[self.object_qpos]
        state[7] = data.qpos[self.button_qpos]
        state[8] = data.qpos[self.door_qpos]
        return state

    def episode_params(self, record: MicrowaveRecord) -> dict[str, Any]:
        return {"object_mass": self.object_mass}
