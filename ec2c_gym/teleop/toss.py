"""The toss task's scripted operator: grasp, wind up, swing at a practised speed, let go."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.toss import TossEnv
from ec2c_gym.tasks.toss import CUBE_HALF
from ec2c_gym.teleop.base import ScriptedOperator, move_toward

#: Edge of the cube (m).
CUBE_WIDTH_M = 2 * CUBE_HALF
GRIPPER_OPEN_M = 0.088
#: Swing geometry in the throw plane (distance from the base axis r, height z; m): wind-up
#: point, end of the commanded line, and the distance over which the command accelerates.
WINDUP_RZ = (0.18, 0.12)
SWING_END_RZ = (0.55, 0.40)
ACCEL_DISTANCE = 0.12
#: The operator's practised throw: cruise speed of the commanded swing (m/s, first row) and
#: the distance from the base (m, second row) at which the cube then lands, measured on the
#: nominal scene with the default controller (release 0.08 m before the end of the line; the
#: landing distance moves in steps of about 6 cm as the release shifts by one 60 Hz tick).
SWING_TABLE = ((1.30, 1.45, 1.60, 1.72, 1.80), (0.820, 0.905, 0.981, 1.049, 1.114))


class TossOperator(ScriptedOperator):
    """Privileged tossing operator (a human who sees the cube and the bin).

    Phases: approach above the cube, descend, close to ``grip_width`` (12 mm narrower than the
    cube: about 6 N per finger), lift, turn toward the bin and wind up with the gripper pitched
    ``throw_pitch`` (fingers pointing forward-down, so the cube leaves sideways out of the open
    fingers rather than into the palm), then swing the command along a straight line rising at
    about 37 degrees, accelerating over 0.12 m to a cruise speed chosen from the bin's distance
    with :data:`SWING_TABLE` (the practised feel of a human thrower), and open the gripper
    ``release_before_end`` before the end of the line. The command keeps moving at the cruise
    speed after the open command (velocity continuity: the command latency and the fingers'
    opening take about three ticks, and a command that stopped at the release point would brake
    the hand while the cube is still held).

    Args:
        speed: Free-space speed of the commanded TCP (m/s).
        grip_width: Commanded gripper width while holding (m).
        swing_speed: Cruise speed of the commanded swing (m/s); None: from the bin distance
            through :data:`SWING_TABLE`.
        throw_pitch: Gripper pitch during the throw (rad).
        release_before_end: The gripper is told to open when the command is this far (m)
            from the end of the swing line.
    """

    def __init__(
        self,
        speed: float = 0.3,
        grip_width: float = CUBE_WIDTH_M - 0.012,
        swing_speed: float | None = None,
        throw_pitch: float = -0.785,
        release_before_end: float = 0.08,
    ) -> None:
        self.speed = speed
        self.grip_width = grip_width
        self.swing_speed = swing_speed
        self.throw_pitch = throw_pitch
        self.release_before_end = release_before_end

    def reset(self, env: gym.Env, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self.env: TossEnv = env.unwrapped  # type: ignore[assignment]
        self.dt = self.env.control_dt
        self.cmd = info["command"].copy()
        self.phase = "approach"
        self.timer = 0
        bin_xy = self.env.bin_centre()[:2]
        self.yaw = math.atan2(bin_xy[1], bin_xy[0])
        self.target_range = float(np.hypot(*bin_xy))
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        self.windup = np.array([WINDUP_RZ[0] * c, WINDUP_RZ[0] * s, WINDUP_RZ[1]])
        self.swing_end = np.array([SWING_END_RZ[0] * c, SWING_END_RZ[0] * s, SWING_END_RZ[1]])
        self.released = False
        self.cube_yaw = 0.0

    def _goto(self, xyz: np.ndarray, speed: float) -> bool:
        self.cmd[:3] = move_toward(self.cmd[:3], xyz, speed * self.dt)
        return bool(np.allclose(self.cmd[:3], xyz))

    def _turn(self, rpy: tuple[float, float, float], rate: float = 1.5) -> bool:
        goal = np.array(rpy)
        self.cmd[3:6] = move_toward(self.cmd[3:6], goal, rate * self.dt)
        return bool(np.allclose(self.cmd[3:6], goal))

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        env = self.env
        cube = env.cube_position()
        self.timer += 1
        if self.phase == "approach":
            q = env.cube_quaternion()
            yaw = 2.0 * math.atan2(q[3], q[0])
            self.cube_yaw = (yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4
            self.cmd[6] = CUBE_WIDTH_M + 0.025
            self._turn((0.0, 0.0, self.cube_yaw))
            if self._goto(np.array([cube[0], cube[1], 0.10]), self.speed):
                self.phase, self.timer = "descend", 0
        elif self.phase == "descend":
            self._turn((0.0, 0.0, self.cube_yaw))
            if self._goto(np.array([cube[0], cube[1], CUBE_HALF + 0.017]), self.speed * 0.5):
                if self.timer > 20:
                    self.phase, self.timer = "close", 0
        elif self.phase == "close":
            self.cmd[6] = max(self.grip_width, self.cmd[6] - 0.1 * self.dt)
            if self.timer > 25:
                self.phase, self.timer = "lift", 0
        elif self.phase == "lift":
            if self._goto(np.array([self.cmd[0], self.cmd[1], 0.15]), self.speed):
                self.phase, self.timer = "windup", 0
        elif self.phase == "windup":
            turned = self._turn((0.0, self.throw_pitch, self.yaw))
            if self._goto(self.windup, self.speed) and turned and self.timer > 60:
                self.phase, self.timer = "swing", 0
                self.s = 0.0
                self.v = 0.0
                self.length = float(np.linalg.norm(self.swing_end - self.windup))
                self.unit = (self.swing_end - self.windup) / self.length
                self.cruise = self.swing_speed or float(
                    np.interp(self.target_range, *SWING_TABLE[::-1])
                )
                self.accel = self.cruise**2 / (2.0 * ACCEL_DISTANCE)
        elif self.phase == "swing":
            self.v = min(self.cruise, self.v + self.accel * self.dt)
            self.s = min(self.length, self.s + self.v * self.dt)
            self.cmd[:3] = self.windup + self.unit * self.s
            if not self.released and self.s >= self.length - self.release_before_end:
                self.released = True
            if self.released:
                self.cmd[6] = GRIPPER_OPEN_M
            if self.s >= self.length:
                self.phase, self.timer = "follow", 0
        return self.cmd.copy()
