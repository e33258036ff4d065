"""The conveyor-sorting operator: track the moving box, clamp it, lift, drop it in its bin."""

from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.episode import run_episode
from ec2c_gym.envs.views import task_view
from ec2c_gym.operators.base import ScriptedOperator, move_toward
from ec2c_gym.tasks.conveyor import OBJECT_WIDTH_M, ConveyorSortTask
from ec2c_gym.tasks.view import TaskView


class ConveyorOperator(ScriptedOperator):
    """Privileged conveyor-sorting operator (a human who knows the box's mass).

    Phases: ``approach`` (catch up with the box and hover ``hover_height`` above its grasp
    height, leading it by the belt travel during ``lead_time``, which absorbs the command
    latency and the servo's tracking lag), ``descend`` (come down onto it while tracking),
    ``close`` (close to ``grip_width``, 12 mm narrower than the box, so the servo clamps it with
    about 6 N per finger; from here the command moves with the belt open loop), ``lift`` (a
    minimum-jerk rise of ``lift_height`` over ``lift_time`` seconds, still moving with the belt;
    the heavier box makes the execution sag further below the command: the mass cue),
    ``hold`` (a short pause at the top), ``carry`` (to above the bin for the box's mass, which
    the operator knows), ``lower``, ``release`` and ``retreat``.

    :attr:`lift_tick` is the episode step (0-based) at which the lift began, and
    :attr:`lift_ticks` the number of steps of the lift and hold, for aligning mismatch traces.

    Args:
        speed: Free-space speed of the commanded TCP (m/s).
        lead_time: How far ahead of the box (in seconds of belt travel) the command aims (s).
        grip_width: Commanded gripper width while holding (m).
        lift_height: Height of the lift above the grasp (m).
        lift_time: Duration of the lift (s).
        hold_time: Pause after the lift, before carrying (s).
    """

    transit_phases = (("phase", ("approach", "carry"), 0),)

    #: Gripper width (m) while approaching and after release.
    open_width: float = 0.075
    #: TCP height above the box's centre when grasping (m): the pads reach 14 mm below it.
    grasp_offset: float = 0.005
    #: Height of the TCP above its grasp height while hovering (m).
    hover_height: float = 0.06
    #: TCP height (m) at which the box is released above the bin.
    release_z: float = 0.13

    def __init__(
        self,
        speed: float = 0.25,
        lead_time: float = 0.08,
        grip_width: float = OBJECT_WIDTH_M - 0.012,
        lift_height: float = 0.09,
        lift_time: float = 0.8,
        hold_time: float = 0.3,
    ) -> None:
        self.speed = speed
        self.lead_time = lead_time
        self.grip_width = grip_width
        self.lift_height = lift_height
        self.lift_time = lift_time
        self.hold_time = hold_time
        self._nominal_lift = (lift_height, lift_time)
        self.wrist_tilt = (0.0, 0.0)

    def apply_variation(self, variation: Any) -> None:
        """The lift's height and duration scaled from their nominal values, and the wrist
        (roll, pitch) held while lifting and carrying."""
        height, time = self._nominal_lift
        self.lift_height = height * variation.lift_scale
        self.lift_time = time * variation.lift_time_scale
        self.wrist_tilt = tuple(variation.wrist_tilt_rad)

    def reset(self, env: gym.Env | TaskView, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self.view = task_view(env)
        self.task = cast(ConveyorSortTask, self.view.task)
        self.dt = self.view.control_dt
        self.cmd = info["command"].copy()
        self.phase = "approach"
        self.timer = 0
        self.tick = 0
        self.lift_tick: int | None = None
        self.lift_ticks = round((self.lift_time + self.hold_time) / self.dt)
        self.bin = self.task.target_bin(self.view.record)  # decided again when the carry starts

    def _goto(self, xyz: np.ndarray, speed: float) -> bool:
        self.cmd[:3] = move_toward(self.cmd[:3], xyz, speed * self.dt)
        return bool(np.allclose(self.cmd[:3], xyz))

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        task, data = self.task, self.view.data
        obj = task.object_position(data)
        v_belt = task.belt_velocity(data)
        lead = np.array([0.0, v_belt * self.lead_time, 0.0])
        grasp_z = obj[2] + self.grasp_offset
        self.timer += 1
        self.cmd[3:6] = 0.0
        if self.phase in ("lift", "hold", "carry", "lower"):
            self.cmd[3:5] = self.wrist_tilt
        if self.phase == "approach":
            self.cmd[6] = self.open_width
            goal = np.array([obj[0], obj[1], grasp_z + self.hover_height]) + lead
            if self._goto(goal, self.speed) and self.timer > 20:
                self.phase, self.timer = "descend", 0
        elif self.phase == "descend":
            self.cmd[:2] = obj[:2] + lead[:2]
            self.cmd[2] = max(grasp_z, self.cmd[2] - 0.5 * self.speed * self.dt)
            if self.cmd[2] <= grasp_z and self.timer > 10:
                if self.timer > 45:
                    self.phase, self.timer = "close", 0
        elif self.phase == "close":
            # The box moves with the belt; once the fingers touch it, it moves with the hand,
            # so the command now follows the belt open loop rather than the box.
            self.cmd[1] += v_belt * self.dt
            self.cmd[6] = max(self.grip_width, self.cmd[6] - 0.15 * self.dt)
            if self.cmd[6] <= self.grip_width and self.timer > 40:
                self.phase, self.timer = "lift", 0
                self.lift_tick = self.tick
                self.lift_from = self.cmd[2]
        elif self.phase == "lift":
            self.cmd[1] += v_belt * self.dt
            s = min(self.timer * self.dt / self.lift_time, 1.0)
            self.cmd[2] = self.lift_from + self.lift_height * (10 * s**3 - 15 * s**4 + 6 * s**5)
            if s >= 1.0:
                self.phase, self.timer = "hold", 0
        elif self.phase == "hold":
            if self.timer * self.dt >= self.hold_time:
                # The bin for the box's mass, judged now that the box hangs from the hand (a
                # privileged view knows it from the start; a belief learns it from the sag).
                self.bin = self.task.target_bin(self.view.record)
                self.phase, self.timer = "carry", 0
        elif self.phase == "carry":
            goal = np.array([self.bin[0], self.bin[1], self.cmd[2]])
            if self._goto(goal, self.speed):
                self.phase, self.timer = "lower", 0
        elif self.phase == "lower":
            goal = np.array([self.bin[0], self.bin[1], self.release_z])
            if self._goto(goal, 0.5 * self.speed) and self.timer > 10:
                self.phase, self.timer = "release", 0
        elif self.phase == "release":
            self.cmd[6] = min(self.open_width, self.cmd[6] + 0.2 * self.dt)
            if self.timer > 30:
                self.phase, self.timer = "retreat", 0
        elif self.phase == "retreat":
            self._goto(np.array([self.bin[0], self.bin[1], 0.2]), 0.5 * self.speed)
        self.tick += 1
        return self.cmd.copy()


def lift_mismatch(
    env: gym.Env,
    seed: int,
    *,
    heavy: bool | None = None,
    before_s: float = 0.5,
    after_s: float = 1.5,
    operator: ConveyorOperator | None = None,
) -> tuple[np.ndarray, float, bool, dict[str, bool]]:
    """One operator episode: the vertical mismatch around the lift and its peak during it.

    Returns the trace of ``info["mismatch"][2]`` (m) from ``before_s`` before the lift starts to
    ``after_s`` after it (NaN where the episode had not started or had ended), the peak of that
    mismatch during the lift phase (lift and hold; NaN if the operator never lifted), whether the
    box was heavy, and the episode's stage flags. ``heavy`` forces the mass (``None``: the env
    draws it).
    """
    op = operator if operator is not None else ConveyorOperator()
    mismatch_z: list[float] = []
    out = run_episode(
        env,
        op,
        seed,
        options=None if heavy is None else {"heavy": heavy},
        on_step=lambda _o, _i, _a, _no, info: mismatch_z.append(float(info["mismatch"][2])),
    )
    stages = out.stages
    view = op.view
    heavy_box = bool(view.record.heavy)
    before, after = round(before_s / view.control_dt), round(after_s / view.control_dt)
    trace = np.full(before + after, np.nan)
    if op.lift_tick is None:
        return trace, float("nan"), heavy_box, stages
    mz = np.array(mismatch_z)
    start = op.lift_tick - before
    lo, hi = max(start, 0), min(start + before + after, len(mz))
    trace[lo - start : hi - start] = mz[lo:hi]
    peak = float(mz[op.lift_tick : op.lift_tick + op.lift_ticks].max())
    return trace, peak, heavy_box, stages
