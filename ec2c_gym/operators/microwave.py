"""The microwave task's bimanual operator: press beyond the button, place, push the door shut."""

from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.views import task_view
from ec2c_gym.operators.base import ScriptedOperator, move_toward
from ec2c_gym.tasks.microwave import OBJECT_WIDTH_M, MicrowaveTask
from ec2c_gym.tasks.view import TaskView


class MicrowaveOperator(ScriptedOperator):
    """Privileged bimanual operator (it sees the true object, button and door states).

    Right arm: closes its fingers, tilts them forward (``press_pitch``) to poke the button with
    the fingertips and drives its command into the button at ``press_speed`` until the latch
    releases (at most ``max_press_m`` beyond the cap), backs off, grasps the object (12 mm
    narrower than it), tilts the gripper forward (``place_pitch``) to reach into the cavity,
    releases the object above the floor and backs out. Left arm: once the right arm is out,
    sweeps along the open door's outer face and pushes it shut, its command leading the door
    by ``door_lead`` rad, until it latches. Commands are in each arm's own base frame.

    Args:
        speed: Free-space speed of each commanded TCP (m/s).
        press_speed: Speed of the command into the button (m/s).
        press_pitch: Pitch (rad) of the gripper while poking the button.
        max_press_m: Furthest the button command goes beyond the cap surface (m).
        place_pitch: Pitch (rad) of the gripper while reaching into the cavity.
        door_lead: How far (rad) the left arm's target leads the door while closing it.
    """

    transit_phases = (
        ("right_phase", ("to_object",), 1),
        ("left_phase", ("approach",), 0),
    )

    def __init__(
        self,
        speed: float = 0.2,
        press_speed: float = 0.04,
        max_press_m: float = 0.03,
        press_pitch: float = -1.1,
        place_pitch: float = -0.95,
        door_lead: float = 0.25,
    ) -> None:
        self.speed = speed
        self.press_speed = press_speed
        self.max_press_m = max_press_m
        self.press_pitch = press_pitch
        self.place_pitch = place_pitch
        self.door_lead = door_lead

    def reset(self, env: gym.Env | TaskView, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self.view = u = task_view(env)
        self.task = task = cast(MicrowaveTask, u.task)
        self.dt = u.control_dt
        self.base = {
            side: u.data.xpos[arm.base_body].copy()
            for side, arm in zip(("left", "right"), u.arms, strict=True)
        }
        self.cmd = {"left": info["command"][:7].copy(), "right": info["command"][7:].copy()}
        self.home = {k: v.copy() for k, v in self.cmd.items()}
        self.right_phase, self.left_phase = "to_button", "wait"
        self.timer = {"left": 0, "right": 0}
        self.button_body, self.door_body = task.button_body, task.door_body
        self.hinge = u.data.xpos[self.door_body].copy()

    # ------------------------------------------------------------------ helpers
    def _goto(self, side: str, world_xyz: np.ndarray, speed: float) -> bool:
        goal = world_xyz - self.base[side]
        self.cmd[side][:3] = move_toward(self.cmd[side][:3], goal, speed * self.dt)
        return bool(np.allclose(self.cmd[side][:3], goal))

    def _turn(self, side: str, rpy: tuple[float, float, float], rate: float = 1.5) -> bool:
        goal = np.array(rpy)
        self.cmd[side][3:6] = move_toward(self.cmd[side][3:6], goal, rate * self.dt)
        return bool(np.allclose(self.cmd[side][3:6], goal))

    def _set(self, side: str, phase: str) -> None:
        if side == "right":
            self.right_phase = phase
        else:
            self.left_phase = phase
        self.timer[side] = 0

    def _door_point(self, angle: float, radius: float, offset: float) -> np.ndarray:
        """World point on the door's outer face at ``radius`` from the hinge, ``offset`` out."""
        along = np.array([-np.sin(angle), -np.cos(angle), 0.0])
        outward = np.array([-np.cos(angle), np.sin(angle), 0.0])
        return self.hinge + radius * along + (0.016 + offset) * outward

    # ------------------------------------------------------------------ policy
    def set_command(self, command: np.ndarray) -> None:
        """Replace both arms' commands (left arm first, as the env takes them)."""
        command = np.asarray(command, dtype=np.float64)
        self.cmd = {"left": command[:7].copy(), "right": command[7:].copy()}

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        for side in self.timer:
            self.timer[side] += 1
        self._right()
        self._left()
        return np.concatenate([self.cmd["left"], self.cmd["right"]])

    def _right(self) -> None:
        task, d, phase, t = self.task, self.view.data, self.right_phase, self.timer["right"]
        button = d.xpos[self.button_body]
        # Poke with the closed fingertips, tilted forward: the tips lie 19 mm along the
        # approach direction from the TCP; the cap's face is 10 mm in front of its centre.
        pitch = self.press_pitch
        approach = np.array([-np.sin(pitch), 0.0, -np.cos(pitch)])
        tcp_at_face = button - np.array([0.010, 0.0, 0.0]) - 0.019 * approach
        face_x = tcp_at_face[0]
        press_z = tcp_at_face[2]
        obj = task.object_position(d)
        if phase == "to_button":
            self.cmd["right"][6] = 0.0
            turned = self._turn("right", (0.0, pitch, 0.0))
            at = self._goto("right", np.array([face_x - 0.03, button[1], press_z]), self.speed)
            if at and turned:
                self._set("right", "press")
        elif phase == "press":
            if not task.latched(d) or self.cmd["right"][0] + self.base["right"][0] > face_x + (
                self.max_press_m
            ):
                self._set("right", "back_off")
            else:
                self.cmd["right"][0] += self.press_speed * self.dt
        elif phase == "back_off":
            if self._goto("right", np.array([face_x - 0.05, button[1], press_z]), self.speed * 0.5):
                self._set("right", "to_object")
        elif phase == "to_object":
            self._turn("right", (0.0, 0.0, 0.0))
            self.cmd["right"][6] = OBJECT_WIDTH_M + 0.025
            above = np.array([obj[0], obj[1], 0.12])
            if self._goto("right", above, self.speed) and t > 20:
                self._set("right", "descend")
        elif phase == "descend":
            if self._goto("right", np.array([obj[0], obj[1], obj[2] + 0.008]), self.speed * 0.5):
                if t > 15:
                    self._set("right", "grip")
        elif phase == "grip":
            self.cmd["right"][6] = max(OBJECT_WIDTH_M - 0.012, self.cmd["right"][6] - 0.1 * self.dt)
            if t > 30:
                self._set("right", "lift")
        elif phase == "lift":
            if self._goto("right", np.array([obj[0], obj[1], 0.13]), self.speed * 0.6):
                self._set("right", "wait_door")
        elif phase == "wait_door":
            if task.door_angle(d) > 1.0:
                self._set("right", "reach_in")
        elif phase == "reach_in":
            entry = np.array([0.30, -0.03, 0.12])
            rpy = (0.0, self.place_pitch, 0.45)
            turned = self._turn("right", rpy)
            if self._goto("right", entry, self.speed * 0.6) and turned:
                self._set("right", "insert")
        elif phase == "insert":
            if self._goto("right", np.array([0.43, 0.0, 0.08]), self.speed * 0.4) and t > 20:
                self._set("right", "release")
        elif phase == "release":
            self.cmd["right"][6] = min(OBJECT_WIDTH_M + 0.03, self.cmd["right"][6] + 0.1 * self.dt)
            if t > 40:
                self._set("right", "back_out")
        elif phase == "back_out":
            if self._goto("right", np.array([0.26, -0.10, 0.14]), self.speed * 0.5):
                self._set("right", "home")
        elif phase == "home":
            self._turn("right", (0.0, 0.0, 0.0))
            self._goto("right", self.home["right"][:3] + self.base["right"], self.speed)

    def _left(self) -> None:
        task, d, phase, t = self.task, self.view.data, self.left_phase, self.timer["left"]
        angle = task.door_angle(d)
        if phase == "wait":
            if self.right_phase in ("back_out", "home") and task.object_inside(d, self.view.record):
                self._set("left", "approach")
        elif phase == "approach":
            self.cmd["left"][6] = 0.0
            goal = self._door_point(angle, 0.19, 0.05)
            goal[2] = 0.12
            if self._goto("left", goal, self.speed) and t > 10:
                self._set("left", "push")
        elif phase == "push":
            target = self._door_point(angle - self.door_lead, 0.19, 0.0)
            target[2] = 0.12
            self._goto("left", target, self.speed * 0.5)
            if task.latched(d):
                self._set("left", "retreat")
        elif phase == "retreat":
            goal = self._door_point(0.0, 0.19, 0.06)
            goal[2] = 0.14
            self._goto("left", goal, self.speed * 0.5)
