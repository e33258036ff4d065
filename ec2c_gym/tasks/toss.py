"""Dynamic tossing (the paper's Dynamic Tossing): throw a cube into a bin beyond reach."""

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
    both_touching,
    check_range,
    closeness,
    free_joint_slices,
    sensor_adrs,
)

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


@dataclass
class TossRecord(TaskRecord):
    bin_xy: tuple[float, float] = (0.95, 0.0)
    #: Sticky: the cube has been lifted between both fingers (only a thrown cube lands).
    grasped: bool = False


class TossTask(Task):
    """Grasp the cube and throw it into the bin beyond the arm's reach."""

    xml_file: ClassVar[str] = "tasks/toss.xml"
    task_state_dim: ClassVar[int] = 13
    state_kinds: ClassVar[str] = "pppqqqqvvvppp"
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

    def bind(self, model: Any, arms: list[Any]) -> None:
        self.bin_mocap = int(model.body("bin").mocapid[0])
        self.cube_qpos, self.cube_qvel = free_joint_slices(model, "toss_cube_free")
        self.cube_body = int(model.body("toss_cube").id)
        self.touch = sensor_adrs(model, "cube_touch_left", "cube_touch_right")
        self.tcp = int(arms[0].tcp_site)
        self.arm = arms[0]

    def reset(self, data: Any, rng: np.random.Generator, options: dict[str, Any]) -> TossRecord:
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
        return TossRecord(bin_xy=(float(bin_xy[0]), float(bin_xy[1])))

    def bin_centre(self, record: TossRecord) -> np.ndarray:
        """True centre of the bin's floor top (m, base frame)."""
        return np.array([*record.bin_xy, BIN_FLOOR_Z])

    def in_bin(self, data: Any, record: TossRecord) -> bool:
        """Whether the cube's centre is inside the bin's inner footprint and below its rim."""
        x, y, z = data.xpos[self.cube_body].tolist()
        return _inside(x, y, z, record.bin_xy)

    def update(self, data: Any, record: TossRecord) -> None:
        held = both_touching(data.sensordata, self.touch)
        record.grasped = record.grasped or (
            held and data.xpos[self.cube_body, 2] > CUBE_HALF + 0.01
        )

    def evaluate(self, data: Any, record: TossRecord) -> Evaluation:
        x, y, z = data.xpos[self.cube_body].tolist()
        vx, vy, vz, wx, wy, wz = data.qvel[self.cube_qvel].tolist()
        grasped = both_touching(data.sensordata, self.touch) and z > CUBE_HALF + 0.01
        inside = _inside(x, y, z, record.bin_xy)
        resting = vx * vx + vy * vy + vz * vz < REST_SPEED * REST_SPEED and (
            wx * wx + wy * wy + wz * wz < REST_ANGVEL * REST_ANGVEL
        )
        # Only a cube the arm held and threw lands: one swatted off the table does not.
        success = inside and resting and record.grasped
        bx, by = record.bin_xy
        tx, ty, tz = data.site_xpos[self.tcp].tolist()
        # Once the cube has been held, reaching for it is done: the throw must not cost it.
        reach = 1.0 if record.grasped else closeness(math.dist((tx, ty, tz), (x, y, z)), 0.1)
        above_bin = (bx, by, BIN_FLOOR_Z + 0.1)
        terms = self.terms(
            reach=reach,
            grasp=float(grasped and around(data, self.arm, CUBE_WIDTH_M)),
            toward=float(record.grasped) * closeness(math.dist((x, y, z), above_bin), 0.2),
            inside=float(inside),
            success=float(success),
        )
        stages = self.stages(grasped, inside, resting, success)
        return Evaluation(stages, success, terms)

    def task_state(self, data: Any, record: TossRecord) -> np.ndarray:
        state = np.empty(13)
        state[:7] = data.qpos[self.cube_qpos]
        state[7:10] = data.qvel[self.cube_qvel][:3]
        state[10:] = (*record.bin_xy, BIN_FLOOR_Z)
        return state

    def episode_params(self, record: TossRecord) -> dict[str, Any]:
        return {"object_mass": self.object_mass}


def _inside(x: float, y: float, z: float, bin_xy: tuple[float, float]) -> bool:
    return (
        abs(x - bin_xy[0]) < BIN_INNER_HALF
        and abs(y - bin_xy[1]) < BIN_INNER_HALF
        and BIN_FLOOR_Z < z < BIN_RIM_Z
    )
