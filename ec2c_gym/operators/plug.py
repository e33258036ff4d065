"""PlugClear's scripted operator: grip tighter than the plug, push beyond the floor.

PlugBlind's, which aims at the blind estimate and corrects after a felt jam, is
:mod:`ec2c_gym.operators.plug_blind`.
"""

from __future__ import annotations

from typing import Any, ClassVar, cast

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.views import task_view
from ec2c_gym.operators.base import ScriptedOperator, move_toward
from ec2c_gym.tasks.plug import (
    FACEPLATE_Z,
    GRASP_OFFSET_M,
    INSERT_DEPTH,
    PLUG_WIDTH_M,
    PlugTask,
)
from ec2c_gym.tasks.view import TaskView


class PlugOperator(ScriptedOperator):
    """Privileged plug-insertion operator (a human with a side view).

    Phases: approach above the plug, descend, close to ``grip_width`` (12 mm narrower than
    the plug, so the servo clamps with about 6 N per finger), lift, carry the prongs above the
    holes while turning them to the socket's yaw (1 rad/s), align them there with an integral
    correction on the measured prong-tip position (this absorbs gravity sag, latency and the
    grasp offset, as a human watching the plug would), then push the command ``push_depth``
    beyond the socket floor so that the servo's offset drives the prongs home. A jam makes it
    pull the prongs out and realign.

    Args:
        speed: Free-space speed of the commanded TCP (m/s).
        insert_speed: Speed of the command during insertion (m/s).
        grip_width: Commanded gripper width while holding (m).
        push_depth: How far below full insertion the command goes (m).
        jam_s: If the prongs make no progress into the holes for this long (s) short of the
            success depth, the operator pulls them out and aligns again (``retries`` counts).
        back_off_s: How long (s) the hand lifts after a jam before it aligns again.
        align_s: The longest alignment (s) before the push starts (it starts earlier once the
            prongs stay within 0.4 mm of the holes for 10 ticks).
    """

    transit_phases = (("phase", ("approach", "carry"), 0),)
    fine_phases: ClassVar[tuple[tuple[str, tuple[str, ...]], ...]] = (
        ("phase", ("align", "insert")),
    )

    def __init__(
        self,
        speed: float = 0.15,
        insert_speed: float = 0.03,
        grip_width: float = PLUG_WIDTH_M - 0.012,
        push_depth: float = 0.012,
        jam_s: float = 0.75,
        back_off_s: float = 0.2,
        align_s: float = 4.0,
    ) -> None:
        self.speed = speed
        self.insert_speed = insert_speed
        self.grip_width = grip_width
        self.push_depth = push_depth
        self.jam_s = jam_s
        self.back_off_s = back_off_s
        self.align_s = align_s

    def reset(self, env: gym.Env | TaskView, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self.view = task_view(env)
        self.task = cast(PlugTask, self.view.task)
        self.dt = self.view.control_dt
        self.jam_ticks = round(self.jam_s / self.dt)
        self.back_off_ticks = round(self.back_off_s / self.dt)
        self.align_ticks = round(self.align_s / self.dt)
        self.cmd = info["command"].copy()
        self.phase = "approach"
        self.timer = 0
        self.align_ok = 0
        self.retries = 0

    def hole_target(self, obs: dict[str, Any]) -> np.ndarray:
        """Where the operator aims the prongs: the true hole centre (it sees the holes)."""
        return self.task.hole_centre(self.view.record)

    def progress(self, info: dict[str, Any], tips: np.ndarray) -> float:
        """How far the prongs are in (m; larger is deeper), as the operator judges it."""
        return FACEPLATE_Z - tips[2]

    def full_depth(self) -> float:
        """The :meth:`progress` at which the prongs are home (no jam is possible beyond)."""
        return INSERT_DEPTH

    def pull_out(self) -> float:
        """How far (m) above the hand the command goes after a jam: out of the holes."""
        return self.best_depth + 0.006

    def pressing(self, info: dict[str, Any]) -> bool:
        """Whether the prongs press on something: a stall counts as a jam only then (this
        operator sees the prongs stop on the faceplate)."""
        return True

    def tips(self, obs: dict[str, Any]) -> np.ndarray:
        """The prong tips (2, 3) as the operator sees them: the true ones (its view's)."""
        return self.task.prong_tips(self.view.data)

    def on_jam(self) -> None:
        """Called when the prongs jam, before the operator pulls them out and realigns."""

    def episode_stats(self) -> dict[str, int]:
        return {"retries": self.retries}

    def _goto(self, xyz: np.ndarray, speed: float) -> bool:
        self.cmd[:3] = move_toward(self.cmd[:3], xyz, speed * self.dt)
        return bool(np.allclose(self.cmd[:3], xyz))

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        task, data = self.task, self.view.data
        plug = task.plug_pose(data)[:3]
        hole = self.hole_target(obs)
        tips = self.tips(obs).mean(axis=0)
        self.timer += 1
        self.cmd[3:5] = 0.0
        # Turn the plug to the socket's yaw once it is lifted clear of its holder.
        turning = self.phase in ("carry", "align", "insert")
        yaw_goal = task.socket_yaw(self.view.record) if turning else 0.0
        self.cmd[5] += float(np.clip(yaw_goal - self.cmd[5], -self.dt, self.dt))
        grasp_z = plug[2] + GRASP_OFFSET_M
        if self.phase == "approach":
            self.cmd[6] = PLUG_WIDTH_M + 0.02
            if self._goto(np.array([plug[0], plug[1], grasp_z + 0.06]), self.speed):
                self.phase, self.timer = "descend", 0
        elif self.phase == "descend":
            if self._goto(np.array([plug[0], plug[1], grasp_z]), self.speed * 0.5):
                if self.timer > 30:
                    self.phase, self.timer = "close", 0
        elif self.phase == "close":
            self.cmd[6] = max(self.grip_width, self.cmd[6] - 0.1 * self.dt)
            if self.timer > 30:
                self.phase, self.timer = "lift", 0
                self.carry_offset = self.cmd[:3] - tips  # command minus prong tips
        elif self.phase == "lift":
            if self._goto(np.array([self.cmd[0], self.cmd[1], 0.14]), self.speed * 0.7):
                self.phase, self.timer = "carry", 0
        elif self.phase == "carry":
            goal = np.array([hole[0], hole[1], FACEPLATE_Z + 0.02]) + self.carry_offset
            if self._goto(goal, self.speed) and self.timer > 10:
                self.phase, self.timer = "align", 0
        elif self.phase == "align":
            err = hole[:2] - tips[:2]
            goal_z = FACEPLATE_Z + 0.004 - tips[2] + self.cmd[2]
            self.cmd[:2] += 0.08 * err
            self.cmd[2] += np.clip(goal_z - self.cmd[2], -0.01 * self.dt, 0.01 * self.dt)
            self.align_ok = self.align_ok + 1 if np.abs(err).max() < 0.0004 else 0
            if self.align_ok > 10 or self.timer > self.align_ticks:
                self.phase, self.timer = "insert", 0
                self.insert_goal_z = self.cmd[2] - (0.004 + 0.016 + self.push_depth)
                self.best_depth, self.stalled = -1.0, 0
        elif self.phase == "insert":
            err = hole[:2] - tips[:2]
            self.cmd[:2] += 0.03 * err
            self.cmd[2] = max(self.insert_goal_z, self.cmd[2] - self.insert_speed * self.dt)
            depth = self.progress(info, tips)
            if depth > self.best_depth + 0.0005:
                self.best_depth, self.stalled = depth, 0
            else:
                self.stalled += 1
            if (
                self.stalled > self.jam_ticks
                and self.best_depth < self.full_depth()
                and self.pressing(info)
            ):
                # Jammed short of the depth, as a person would feel it: pull the prongs out of
                # the holes (from where the hand is, not from the command pushing below it)
                # and realign.
                self.on_jam()
                self.cmd[2] = info["execution"][2] + self.pull_out()
                self.phase, self.timer = "back_off", 0
                self.retries += 1
        elif self.phase == "back_off":
            # A free motion, not a fine correction: the realignment starts afresh after it.
            if self.timer > self.back_off_ticks:
                self.phase, self.timer, self.align_ok = "align", 0, 0
        return self.cmd.copy()
