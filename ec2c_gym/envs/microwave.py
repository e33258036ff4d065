"""Bimanual microwave sequence: press the stiff button, place the object inside, close the door."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ec2c_gym.config import check_number
from ec2c_gym.envs.base import EC2CEnv, as_slice

#: Nominal object position on the table (m, world frame) before randomisation.
OBJECT_XY = np.array([0.22, -0.33])
OBJECT_REST_Z = 0.025
#: Button depth (m) at which the latch releases: about 10 N against the preloaded spring.
BUTTON_TRIGGER_M = 0.0055
#: Door angle (rad) that counts as open, and below which a door pushed shut latches again.
DOOR_OPEN_RAD = 0.5
DOOR_LATCH_RAD = 0.03
#: The cavity (m, world frame): x, y, z bounds of the space inside the microwave.
CAVITY_LOW = (0.37, -0.12, 0.02)
CAVITY_HIGH = (0.57, 0.12, 0.22)
#: Base position of each arm in the world (m), from microwave.xml's mounts.
ARM_BASES: dict[str, tuple[float, float, float]] = {
    "left/": (0.0, 0.25, 0.0),
    "right/": (0.0, -0.25, 0.0),
}


class MicrowaveEnv(EC2CEnv):
    """Two arms open a latched microwave, put an object inside and close it again.

    ## Description
    The paper's long-horizon bimanual task. A stiff button (preloaded spring, about 10 N to
    trigger) on the microwave's control panel releases the door latch; a hinge spring then swings
    the door open. The object on the table must be grasped, placed inside, and the door pushed
    shut until it latches again. The button stage tests whether a policy keeps the operator's
    contact-generating command offset: the arm's execution stops at the button surface, and
    replaying it as a command never reaches the trigger depth. Each arm works in its own base
    frame (no common calibration, as in the paper): the right arm (bases at y = -0.25 m) presses
    the button and places the object, the left arm (y = +0.25 m) closes the door.

    ## Action Space
    ``Box(14,)`` float64: ``[left, right]``, each the commanded TCP pose
    ``[x, y, z, roll, pitch, yaw, gripper_width]`` in that arm's own base frame (m, rad, m),
    clipped to the workspace and flagged as for every EC2C env.

    ## Observation Space
    As every EC2C env with 14 values per tick and stream (left arm first); ``task_state`` (9,)
    in the world (table) frame: object position (3, 1 mm Gaussian noise) and quaternion (4),
    button depth (m) and door angle (rad). Cameras: ``left/wrist``, ``right/wrist``, ``head``.

    ## Rewards
    The number of stages currently satisfied (Open, Grasp, Place, Close), plus 10 on success.

    ## Starting State
    Both arms at ``home``; door shut and latched; object (3 x 3 x 5 cm, 60 g) uniform in
    ``(0.22, -0.33) +- 0.02`` m on the table.

    ## Episode End
    Terminated on success: the door, opened at least 0.5 rad, is latched again with the object
    resting inside the cavity. Truncated after 30 s (1800 steps) or on a physics instability.

    ## Arguments
    The controller and observation knobs of every EC2C env (applied to both arms), plus
    ``object_mass`` (kg, default 0.06).

    ## Version History
    * v0: initial release.
    """

    xml_file: ClassVar[str] = "tasks/microwave.xml"
    arm_prefixes: ClassVar[tuple[str, ...]] = ("left/", "right/")
    task_state_dim: ClassVar[int] = 9
    episode_s: ClassVar[float] = 30.0
    perception_noise_m: ClassVar[float] = 0.001

    def __init__(self, *, object_mass: float = 0.06, **kwargs) -> None:
        self.object_mass = check_number("object_mass", object_mass)
        if not 0.01 <= self.object_mass <= 0.5:
            raise ValueError(f"object_mass must be in [0.01, 0.5] kg, got {object_mass}")
        super().__init__(**kwargs)
        m = self.model
        obj = m.joint("object_free")
        self._object_qpos = slice(obj.qposadr[0], obj.qposadr[0] + 7)
        self._object_body = m.body("object").id
        self._button_qpos = int(m.joint("button_slide").qposadr[0])
        self._door_qpos = int(m.joint("door_hinge").qposadr[0])
        self._latch = m.equality("door_latch").id
        self._touch_adr = as_slice(
            np.array([m.sensor("object_touch_left").adr[0], m.sensor("object_touch_right").adr[0]])
        )

    def _configure_task(self) -> None:
        self.model.body("object").mass[0] = self.object_mass

    def _reset_task(self, rng: np.random.Generator) -> None:
        d = self.data
        xy = OBJECT_XY + rng.uniform(-0.02, 0.02, 2)
        d.qpos[self._object_qpos] = (xy[0], xy[1], OBJECT_REST_Z, 1.0, 0.0, 0.0, 0.0)
        d.eq_active[self._latch] = 1
        self._opened = False
        self._grasped = False
        self._latched_again = False
        steps = self.episode_steps
        self._noise = rng.normal(0.0, self.perception_noise_m, (steps + 1, 3))
        self._tick = 0

    # ------------------------------------------------------------------ mechanism and scoring
    @property
    def latched(self) -> bool:
        """Whether the door latch currently holds the door shut."""
        return bool(self.data.eq_active[self._latch])

    def door_angle(self) -> float:
        return float(self.data.qpos[self._door_qpos])

    def button_depth(self) -> float:
        return float(self.data.qpos[self._button_qpos])

    def object_inside(self) -> bool:
        x, y, z = self.data.xpos[self._object_body].tolist()
        lo, hi = CAVITY_LOW, CAVITY_HIGH
        return lo[0] < x < hi[0] and lo[1] < y < hi[1] and lo[2] < z < hi[2]

    def _evaluate(self) -> tuple[dict[str, bool], bool, float]:
        d = self.data
        qpos = d.qpos
        door = qpos[self._door_qpos]
        # The latch mechanism: the button releases it, a door pushed shut re-engages it.
        if d.eq_active[self._latch]:
            if qpos[self._button_qpos] >= BUTTON_TRIGGER_M and not self._latched_again:
                d.eq_active[self._latch] = 0
        elif self._opened and door < DOOR_LATCH_RAD:
            d.eq_active[self._latch] = 1
            self._latched_again = True
        if door >= DOOR_OPEN_RAD:
            self._opened = True
        left, right = d.sensordata[self._touch_adr].tolist()
        held = left > 0 and right > 0
        lifted = bool(d.xpos[self._object_body, 2] > OBJECT_REST_Z + 0.02)
        self._grasped = self._grasped or (held and lifted)
        placed = self.object_inside() and not (left > 0 or right > 0)
        closed = self._latched_again
        stages = {"open": self._opened, "grasp": self._grasped, "place": placed, "close": closed}
        success = self._opened and self._grasped and placed and closed
        reward = float(self._opened + self._grasped + placed + closed) + (10.0 if success else 0)
        return stages, success, reward

    def _task_state(self) -> np.ndarray:
        d = self.data
        state = np.empty(9)
        state[:7] = d.qpos[self._object_qpos]
        state[:3] += self._noise[self._tick % len(self._noise)]
        self._tick += 1
        state[7] = d.qpos[self._button_qpos]
        state[8] = d.qpos[self._door_qpos]
        return state
