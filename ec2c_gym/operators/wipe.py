"""The wipe task's scripted operator: press first, then raster over the ink, keep the offset."""

from __future__ import annotations

import math
from typing import Any, cast

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.views import task_view
from ec2c_gym.operators.base import ScriptedOperator, move_toward
from ec2c_gym.tasks.view import TaskView
from ec2c_gym.tasks.wipe import PAD_DROP, PATCH_CENTRE, PATCH_HALF, TOP_Z, WipeTask

#: Height (m) the TCP travels at when moving over the microwave.
SAFE_Z = 0.22
#: Raster passes (offsets along the microwave's x, m, from the patch centre) and how far past
#: the patch's y edges each stroke runs (m): the pad trails the command by about a centimetre.
PASSES = (-0.03, 0.0, 0.03)
STROKE_OVERRUN = 0.025


class WipeOperator(ScriptedOperator):
    """Privileged wiping operator (a human with a side view, as in the paper).

    Phases: rise, move above the first stroke, lower the pad onto the top, then **press**:
    lower the command below the surface until the pad's contact force reads ``press_force``
    (the servo's offset produces the force; the operator sees the sponge compress), and only
    then **wipe**: strokes along the microwave's y axis over the ink patch, three passes that
    overlap by 10 mm, at ``wipe_speed``, while holding the pressing offset (a slow integral
    correction keeps the force near ``press_force`` as the stiffness changes along the stroke).
    The strokes run past the patch by ``STROKE_OVERRUN`` because the pad trails the command.
    If ink remains after the raster (the operator sees it), the raster is repeated.

    ``press_force=None`` is the variant without a pressing offset: the command goes to the
    surface (pad face at the top) and wipes there, as an E2E policy that clones the execution
    would; the servo's gravity sag alone then presses with 3 N (9 N peaks while sliding), below
    the 10 N that erases.

    Args:
        speed: Free-space speed of the commanded TCP (m/s).
        wipe_speed: Speed of the command along the strokes (m/s).
        press_force: Pad normal force (N) to reach before and hold during the strokes, or
            None for no pressing offset.
        grip_width: Commanded gripper width (m): the fingers rest on the wiper's handle.
    """

    transit_phases = (("phase", ("rise", "approach"), 0),)

    def __init__(
        self,
        speed: float = 0.15,
        wipe_speed: float = 0.05,
        press_force: float | None = 14.0,
        grip_width: float = 0.02,
    ) -> None:
        self.speed = speed
        self.wipe_speed = wipe_speed
        self.press_force = press_force
        self.grip_width = grip_width

    def reset(self, env: gym.Env | TaskView, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self.view = task_view(env)
        self.task = cast(WipeTask, self.view.task)
        self.dt = self.view.control_dt
        self.cmd = info["command"].copy()
        self.phase = "rise"
        self.timer = 0
        self.offset = 0.0  # command below the surface (m)
        self.waypoints = self._raster()
        self.wp = 0

    @staticmethod
    def _raster() -> list[tuple[float, float]]:
        """Stroke end points (u, v) in the microwave's frame."""
        v_end = PATCH_HALF[1] - 0.025 + STROKE_OVERRUN
        points = []
        for i, du in enumerate(PASSES):
            u = PATCH_CENTRE[0] + du
            v0, v1 = (-v_end, v_end) if i % 2 == 0 else (v_end, -v_end)
            points += [(u, PATCH_CENTRE[1] + v0), (u, PATCH_CENTRE[1] + v1)]
        return points

    def _frame(self) -> tuple[np.ndarray, np.ndarray, float]:
        task, data = self.task, self.view.data
        rot = task.body_rotation(data)
        return task.body_pose(data)[:3], rot, math.atan2(rot[1, 0], rot[0, 0])

    def _surface_point(self, u: float, v: float) -> np.ndarray:
        """The TCP position that puts the pad's face on the top at (u, v)."""
        centre, rot, _ = self._frame()
        return centre + rot @ np.array([u, v, TOP_Z + PAD_DROP])

    def _goto(self, xyz: np.ndarray, speed: float) -> bool:
        self.cmd[:3] = move_toward(self.cmd[:3], xyz, speed * self.dt)
        return bool(np.allclose(self.cmd[:3], xyz))

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        self.timer += 1
        _, _, yaw = self._frame()
        self.cmd[3:5] = 0.0
        self.cmd[5] = yaw
        self.cmd[6] = self.grip_width
        force = float(self.task.pad_force(self.view.data)[2])
        start = self._surface_point(*self.waypoints[0])
        if self.phase == "rise":
            if self._goto(np.array([self.cmd[0], self.cmd[1], SAFE_Z]), self.speed):
                self.phase = "approach"
        elif self.phase == "approach":
            if self._goto(np.array([start[0], start[1], SAFE_Z]), self.speed):
                self.phase = "lower"
        elif self.phase == "lower":
            if self._goto(start + np.array([0.0, 0.0, 0.003]), self.speed * 0.5):
                self.phase, self.timer = "touch", 0
        elif self.phase == "touch":
            # Onto the surface slowly; without a pressing offset, stay there.
            if self._goto(start, 0.01) and self.timer > 20:
                self.phase = "press" if self.press_force is not None else "wipe"
        elif self.phase == "press":
            # Deepen the command until the contact force shows, before any lateral motion.
            self.offset += 0.01 * self.dt
            self.cmd[:3] = start - np.array([0.0, 0.0, self.offset])
            if self.press_force is not None and force >= self.press_force:
                self.phase, self.timer = "wipe", 0
        elif self.phase == "wipe":
            if self.press_force is not None:
                err = self.press_force - force
                self.offset += float(np.clip(0.002 * err, -0.01, 0.01)) * self.dt
            goal = self._surface_point(*self.waypoints[self.wp])
            goal[2] -= self.offset
            self.cmd[2] = goal[2]
            if self._goto(goal, self.wipe_speed):
                self.wp += 1
                if self.wp == len(self.waypoints):
                    if self.task.fraction_erased(self.view.record) < 1.0:
                        self.wp = 0
                    else:
                        self.phase = "lift"
        elif self.phase == "lift":
            self._goto(np.array([self.cmd[0], self.cmd[1], SAFE_Z]), self.speed)
        return self.cmd.copy()
