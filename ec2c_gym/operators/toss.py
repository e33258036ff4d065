"""The toss task's scripted operator: grasp, wind up, lob within the joint velocity limits."""

from __future__ import annotations

import math
from typing import Any, cast

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.views import task_view
from ec2c_gym.operators.base import ScriptedOperator, move_toward
from ec2c_gym.robot.constants import JOINT_VELOCITY_LIMITS_RAD_S
from ec2c_gym.tasks.toss import CUBE_HALF, CUBE_WIDTH_M, TossTask
from ec2c_gym.tasks.view import TaskView

GRIPPER_OPEN_M = 0.088
#: The throw, planned in joint space because the joint velocity limits (not the workspace) bound
#: it: the configuration of release (joints 2-4, rad; joint 1 faces the bin, 5 and 6 stay 0), the
#: direction each of joints 2-4 turns as a fraction of the swing rate (an underhand lob: elbow and
#: wrist opening at full rate, the shoulder lifting at a quarter), and how long each accelerates
#: to its speed before the release (s). The hand path is chosen so that its direction turns
#: slowly (about 6 rad/s, half the earlier wrist flick's 12.6) and the release lies at the
#: maximum of the landing range over release time: a release a few ticks early or late (a
#: gripper, a person, 20 Hz chunks) only shortens the throw to second order. The cube leaves at
#: about 1.5 m/s, 50-55 degrees up, 0.55 m out and 0.19 m up.
RELEASE_Q = (2.12, 1.92, -0.61)
SWING_SIGNS = (0.25, 1.0, 1.0)
RUNUP_S = (0.25, 0.25, 0.25)
#: The operator's practised throw: the swing speed as a fraction of the joint velocity limits
#: (first row) and the distance from the base (m, second row) at which the cube then passes the
#: bin's rim height, measured with the default controller and the bin moved out of the cube's
#: way (a bounce off its wall would corrupt the reading; seeds 0-2 agree to 1 mm).
SWING_TABLE = (
    (0.60, 0.64, 0.68, 0.72, 0.76, 0.80, 0.84, 0.88, 0.92),
    (0.796, 0.822, 0.849, 0.877, 0.907, 0.937, 0.969, 1.002, 1.036),
)
#: Where the practised throw aims: this far short of the bin's centre at rim height (m). Zero,
#: since the release is at the range's maximum: any timing error lands short, and the falling
#: cube still travels forward into the bin.
AIM_SHORT_M = 0.0


class TossOperator(ScriptedOperator):
    """Privileged tossing operator (a human who sees the cube and the bin).

    Phases: approach above the cube, descend, close to ``grip_width`` (12 mm narrower than the
    cube: about 6 N per finger), lift, move to the wind-up pose, swing, follow through. The
    swing is a joint-space lob within the servo's joint velocity limits (:data:`RELEASE_Q`):
    joints 2-4 accelerate over their run-ups (:data:`RUNUP_S`) to ``swing_fraction`` of their
    limits, reaching them together at the release configuration, and keep turning at that speed
    through the follow-through; the command is the forward kinematics of that joint motion (the
    command is still a TCP pose). The gripper is told to open ``release_delay_s`` after the
    commanded release configuration, which with the command latency and the servo lag is where
    the executed arm passes it. The swing speed is chosen from the bin's distance with
    :data:`SWING_TABLE` (the practised feel of a human thrower). The command keeps moving after
    the open command (velocity continuity: a command that stopped at the release point would
    brake the hand while the cube is still held).

    Release timing: the release configuration and the open command (4 ticks after it, where the
    executed arm is near full speed) sit at the maximum of the landing range over release time
    on a hand path whose direction turns at about 6 rad/s, so the throw tolerates the timing
    error that chunked execution gives (the open command quantised to 20 Hz model steps, the
    arc replaced by 50 ms chords). Measured at 60 Hz on seeds 0-9, open command shifted by
    -3..+3 ticks: 0, 10, 10, 10, 10, 10, 9 of 10 (the earlier wrist flick: 10/10 only within
    +-1 tick). Through ``run_cell(..., 0.1, ...)`` on seeds 0-49: inpaint 50/50, sync 40/50
    (before the sync planner said when it holds).
    Sync's failures: the robot holds its command for 0.1 s every 0.85 s, and a hold that falls
    in the last ~0.17 s before the open command brakes the arm, which has not recovered its
    speed when the cube leaves (holds earlier in the run-up or after the open command are
    harmless). A person at 60 Hz knows no such holds; a chunk planner that knows it executes in
    sync says how many ticks remain before the next one (:meth:`tell_pause`), and the operator,
    ready to swing, then waits at the wind-up pose until the run-up and the open command fit in
    one chunk (:meth:`_swing_fits`; ``docs/operators.md`` has the measured effect).

    Args:
        speed: Free-space speed of the commanded TCP (m/s).
        grip_width: Commanded gripper width while holding (m).
        swing_fraction: The swing's joint speeds as a fraction of the velocity limits; None:
            from the bin distance through :data:`SWING_TABLE`.
        release_delay_s: The open command's time after the commanded release configuration (s).
        follow_s: Duration of the follow-through at swing speed (s).
    """

    transit_phases = (("phase", ("approach", "lift", "windup"), 0),)

    def __init__(
        self,
        speed: float = 0.3,
        grip_width: float = CUBE_WIDTH_M - 0.012,
        swing_fraction: float | None = None,
        release_delay_s: float = 0.065,
        follow_s: float = 0.2,
    ) -> None:
        self.speed = speed
        self.grip_width = grip_width
        self.swing_fraction = swing_fraction
        self.release_delay_s = release_delay_s
        self.follow_s = follow_s

    def reset(self, env: gym.Env | TaskView, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self.view = task_view(env)
        self.task = cast(TossTask, self.view.task)
        self.dt = self.view.control_dt
        self.cmd = info["command"].copy()
        self.phase = "approach"
        self.timer = 0
        bin_xy = self.task.bin_centre(self.view.record)[:2]
        yaw = math.atan2(bin_xy[1], bin_xy[0])
        target = float(np.hypot(*bin_xy)) - AIM_SHORT_M
        fraction = self.swing_fraction or float(np.interp(target, *SWING_TABLE[::-1]))
        kin = self.view.arms[0].kinematics
        self.q_release = np.array([yaw, *RELEASE_Q, 0.0, 0.0])
        self.q_rate = np.array([0.0, *SWING_SIGNS, 0.0, 0.0]) * fraction
        self.q_rate *= np.asarray(JOINT_VELOCITY_LIMITS_RAD_S)
        self.runup = np.array([0.0, *RUNUP_S, 0.0, 0.0])
        self.q_low, self.q_high = kin.q_lower, kin.q_upper
        self.tau = -float(self.runup.max())
        self.windup = kin.fk(self._swing_q(self.tau))
        self.released = False
        self.cube_yaw = 0.0
        self.tell_pause(None)  # a planner in sync tells it anew before every tick

    @property
    def ballistic(self) -> bool:
        """The swing and its follow-through are a practised feed-forward motion."""
        return self.phase in ("swing", "follow")

    def _swing_q(self, tau: float) -> np.ndarray:
        """Joint configuration at time ``tau`` (s) from the release: each joint accelerates
        uniformly over its run-up to its rate at ``tau = 0``, then keeps it."""
        runup = np.maximum(self.runup, 1e-9)
        before = np.clip(tau + runup, 0.0, runup)
        travel = 0.5 * self.q_rate * before**2 / runup - 0.5 * self.q_rate * runup
        q = self.q_release + travel + self.q_rate * max(tau, 0.0)
        return np.clip(q, self.q_low, self.q_high)

    def _swing_fits(self) -> bool:
        """The run-up and the open command fit before the execution's next hold (always, when
        it never holds): a hold in them brakes the arm before the cube leaves, one after the
        open command is harmless. One tick of margin for the tick the swing starts on. Where
        no chunk is long enough, the swing starts right after a hold."""
        if self.ticks_to_pause is None or self.pause_period is None:
            return True
        swing_s = float(self.runup.max()) + self.release_delay_s
        need = min(math.ceil(swing_s / self.dt) + 1, self.pause_period)
        return self.ticks_to_pause >= need

    def _goto(self, xyz: np.ndarray, speed: float) -> bool:
        self.cmd[:3] = move_toward(self.cmd[:3], xyz, speed * self.dt)
        return bool(np.allclose(self.cmd[:3], xyz))

    def _turn(self, rpy: Any, rate: float = 1.5) -> bool:
        goal = np.asarray(rpy, dtype=np.float64)
        self.cmd[3:6] = move_toward(self.cmd[3:6], goal, rate * self.dt)
        return bool(np.allclose(self.cmd[3:6], goal))

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        task, data = self.task, self.view.data
        cube = task.cube_position(data)
        self.timer += 1
        if self.phase == "approach":
            q = task.cube_quaternion(data)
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
            turned = self._turn(self.windup[3:6])
            ready = self._goto(self.windup[:3], self.speed) and turned and self.timer > 60
            if ready and self._swing_fits():
                self.phase, self.timer = "swing", 0
        elif self.phase == "swing":
            self.tau += self.dt
            self.cmd[:6] = self.view.arms[0].kinematics.fk(self._swing_q(self.tau))
            if self.tau >= self.release_delay_s:
                self.released = True
                self.cmd[6] = GRIPPER_OPEN_M
            if self.tau >= self.follow_s:
                self.phase, self.timer = "follow", 0
        return self.cmd.copy()
