"""Dynamic tossing (the paper's Dynamic Tossing): throw a cube into a bin beyond reach."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ec2c_gym.config import check_number
from ec2c_gym.envs.base import EC2CEnv, as_slice

#: Nominal cube start position on the table (m, base frame) before randomisation.
CUBE_XY = np.array([0.28, -0.10])
#: Half the cube's edge (m): its centre height when it rests on the table.
CUBE_HALF = 0.02
#: Nominal bin centre (m, base frame); ``bin_range`` sets its uniform randomisation.
BIN_XY = np.array([0.95, 0.0])
#: Half the bin's inner width (m), its floor top and wall top heights (m).
BIN_INNER_HALF = 0.11
BIN_FLOOR_Z = 0.01
BIN_RIM_Z = 0.08
#: The cube counts as resting below this linear speed (m/s) and angular speed (rad/s).
REST_SPEED = 0.05
REST_ANGVEL = 0.5
#: Distance (m) from the shoulder axis beyond which the arm cannot reach (documentation).
ARM_REACH = 0.70


class TossEnv(EC2CEnv):
    """Grasp a 40 mm cube and throw it into a bin placed beyond the arm's reach.

    ## Description
    A single ARX-R5-like arm (position servos with finite gains and torque limits, 90 % gravity
    compensation, 30 ms command latency) grasps a 60 g, 40 mm cube from the table and throws
    it into an open bin (inner 0.22 x 0.22 m, walls 0.07 m high) whose centre lies 0.90 to
    1.00 m in front of the base, beyond the arm's reach (about 0.70 m from the shoulder: the
    bin's near wall is at least 0.79 m away). Nothing can be placed: the cube must leave the
    hand with the right velocity at the right moment. The command latency and the servo lag
    mean that the executed swing trails the commanded one by several centimetres, and the
    gripper opens 30 ms after it is told to, so release timing and a smooth, continuous
    command (no stop before release) decide where the cube lands: the paper's velocity
    continuity under latency. The cube leaves the hand at 1.5 to 1.9 m/s and reaches the bin at
    under 3 m/s, i.e. under 6.5 mm per 480 Hz physics step: less than the bin's 15 mm walls and
    the 40 mm cube, so it cannot tunnel through them. (The servo torque limits cap the swing:
    commanded lines faster than about 3 m/s are not followed.)

    ## Action Space
    ``Box(7,)`` float64: the commanded TCP pose in the arm's base frame,
    ``[x, y, z, roll, pitch, yaw, gripper_width]`` (m, rad, m), as in every EC2C env
    (extrinsic XYZ roll-pitch-yaw; identity = gripper pointing down, fingers along y).
    Commands outside the workspace are clipped and flagged in ``info["command_clipped"]``.

    ## Observation Space
    A ``Dict``: ``execution`` and/or ``command`` (``(obs_history, 7)``), ``state`` (flattened
    ``[E, C]``), ``task_state`` (13: cube position (3), quaternion w,x,y,z (4), linear
    velocity (3), bin centre on its floor (3); 1 mm Gaussian noise on positions and 10 mm/s on
    the velocity, drawn once per episode for every tick) and, with ``cameras``, ``images``.
    The paper uses ``obs_history=9`` for this dynamic task.

    ## Rewards
    Dense: ``-distance(cube, point 0.1 m above the bin centre)`` every step, plus 1 while the
    cube is grasped, plus 2 while it is inside the bin's footprint below the rim, plus 10 on
    success.

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, gripper 20 mm open). The
    cube rests on the table, uniform in ``(0.28, -0.10) +- 0.02`` m with a yaw uniform in
    +-0.3 rad; the bin centre is uniform in ``(0.95, 0.0) +- (bin_range, bin_range)`` m.

    ## Episode End
    Terminated on success: the cube's centre inside the bin's inner footprint and below its rim,
    at rest (speed under 0.05 m/s and 0.5 rad/s). Truncated after 10 s (600 steps) or on a
    physics instability. A cube that has come to rest anywhere else is not a success (the
    episode runs on until it is truncated).

    ## Arguments
    The controller and observation knobs of every EC2C env (``obs_mode``, ``obs_history``,
    ``cameras``, ``image_size``, ``task_state``, ``gain_scale``, ``gravcomp_scale``,
    ``command_delay``, ``payload_mass``, ``render_mode``...), plus ``object_mass`` (kg, default
    0.06, in [0.01, 0.3]) and ``bin_range`` (m, default 0.05, in [0, 0.08]: half-range of the
    bin centre's uniform randomisation along x and y).

    ## Version History
    * v0: initial release.
    """

    xml_file: ClassVar[str] = "tasks/toss.xml"
    task_state_dim: ClassVar[int] = 13
    episode_s: ClassVar[float] = 10.0
    #: Standard deviations of the task-state's position (m) and velocity (m/s) noise.
    perception_noise_m: ClassVar[float] = 0.001
    perception_noise_mps: ClassVar[float] = 0.01

    def __init__(self, *, object_mass: float = 0.06, bin_range: float = 0.05, **kwargs) -> None:
        self.object_mass = check_number("object_mass", object_mass)
        if not 0.01 <= self.object_mass <= 0.3:
            raise ValueError(f"object_mass must be in [0.01, 0.3] kg, got {object_mass}")
        self.bin_range = check_number("bin_range", bin_range)
        if not 0.0 <= self.bin_range <= 0.08:
            raise ValueError(f"bin_range must be in [0, 0.08] m, got {bin_range}")
        super().__init__(**kwargs)
        m = self.model
        self._bin_mocap = m.body("bin").mocapid[0]
        joint = m.joint("toss_cube_free")
        self._cube_qpos = slice(joint.qposadr[0], joint.qposadr[0] + 7)
        self._cube_qvel = slice(joint.dofadr[0], joint.dofadr[0] + 6)
        self._cube_body = m.body("toss_cube").id
        self._touch_adr = as_slice(
            np.array([m.sensor("cube_touch_left").adr[0], m.sensor("cube_touch_right").adr[0]])
        )
        self._bin_xy = BIN_XY.copy()

    def _configure_task(self) -> None:
        m = self.model
        body = m.body("toss_cube").id
        # From the nominal (XML) values, once: masses never compound across resets.
        scale = self.object_mass / m.body_mass[body]
        m.body_mass[body] = self.object_mass
        m.body_inertia[body] *= scale

    def _reset_task(self, rng: np.random.Generator) -> None:
        d = self.data
        cube = CUBE_XY + rng.uniform(-0.02, 0.02, 2)
        yaw = rng.uniform(-0.3, 0.3)
        d.qpos[self._cube_qpos] = (
            cube[0],
            cube[1],
            CUBE_HALF,
            math.cos(0.5 * yaw),
            0.0,
            0.0,
            math.sin(0.5 * yaw),
        )
        self._bin_xy = BIN_XY + rng.uniform(-self.bin_range, self.bin_range, 2)
        d.mocap_pos[self._bin_mocap, :2] = self._bin_xy
        self._bin = (float(self._bin_xy[0]), float(self._bin_xy[1]))
        steps = self.episode_steps
        noise = np.empty((steps + 1, 9))
        noise[:, :6] = rng.normal(0.0, self.perception_noise_m, (steps + 1, 6))
        noise[:, 6:] = rng.normal(0.0, self.perception_noise_mps, (steps + 1, 3))
        self._noise = noise
        self._tick = 0

    # ------------------------------------------------------------------ geometry
    def bin_centre(self) -> np.ndarray:
        """True centre of the bin's floor top (m, base frame)."""
        return np.array([self._bin[0], self._bin[1], BIN_FLOOR_Z])

    def cube_position(self) -> np.ndarray:
        """True position of the cube's centre (m, base frame)."""
        return self.data.xpos[self._cube_body].copy()

    def in_bin(self) -> bool:
        """Whether the cube's centre is inside the bin's inner footprint and below its rim."""
        x, y, z = self.data.xpos[self._cube_body].tolist()
        return _inside(x, y, z, self._bin)

    def _evaluate(self) -> tuple[dict[str, bool], bool, float]:
        d = self.data
        left, right = d.sensordata[self._touch_adr].tolist()
        x, y, z = d.xpos[self._cube_body].tolist()
        vx, vy, vz, wx, wy, wz = d.qvel[self._cube_qvel].tolist()
        grasped = left > 0 and right > 0 and z > CUBE_HALF + 0.01
        inside = _inside(x, y, z, self._bin)
        resting = vx * vx + vy * vy + vz * vz < REST_SPEED * REST_SPEED and (
            wx * wx + wy * wy + wz * wz < REST_ANGVEL * REST_ANGVEL
        )
        success = inside and resting
        dx, dy, dz = x - self._bin[0], y - self._bin[1], z - BIN_FLOOR_Z - 0.1
        reward = -math.sqrt(dx * dx + dy * dy + dz * dz)
        reward += (1.0 if grasped else 0.0) + (2.0 if inside else 0.0) + (10.0 if success else 0.0)
        stages = {"grasped": grasped, "in_bin": inside, "resting": resting, "landed": success}
        return stages, success, reward

    def _task_state(self) -> np.ndarray:
        d = self.data
        noise = self._noise[self._tick % len(self._noise)]
        self._tick += 1
        state = np.empty(13)
        state[:7] = d.qpos[self._cube_qpos]
        state[7:10] = d.qvel[self._cube_qvel][:3]
        state[10:] = (self._bin[0], self._bin[1], BIN_FLOOR_Z)
        state[:3] += noise[:3]
        state[7:10] += noise[6:]
        state[10:] += noise[3:6]
        return state


def _inside(x: float, y: float, z: float, bin_xy: tuple[float, float]) -> bool:
    return (
        abs(x - bin_xy[0]) < BIN_INNER_HALF
        and abs(y - bin_xy[1]) < BIN_INNER_HALF
        and BIN_FLOOR_Z < z < BIN_RIM_Z
    )
