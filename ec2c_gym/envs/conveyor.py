"""Conveyor weight sorting (the paper's Conveyor Weight Sorting): mass from the arm's response."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import mujoco
import numpy as np

from ec2c_gym.config import check_number
from ec2c_gym.envs.base import EC2CEnv, as_slice

#: Belt line: the belt's centre line (x, m) and the height of its top surface (m).
BELT_X = 0.32
BELT_TOP_Z = 0.045
#: Half sizes (m) of the object box along x, y (the finger-closing direction) and z.
OBJECT_HALF = (0.02, 0.0175, 0.025)
#: Height of the object's centre when it rests on the belt (m).
OBJECT_REST_Z = BELT_TOP_Z + OBJECT_HALF[2]
#: Range (m) of the object's start position along the belt (y), upstream of the arm.
START_Y_RANGE = (0.14, 0.22)
#: Half-range (m) of the object's lateral start offset from the belt centre line (x).
LATERAL_RANGE = 0.01
#: Bin centres (x, y, floor top z; m): light objects go left (+y), heavy ones right (-y).
LIGHT_BIN = (0.48, 0.12, 0.005)
HEAVY_BIN = (0.48, -0.12, 0.005)
#: Inner half-width (m) and wall-top height (m) of both bins.
BIN_INNER_HALF = 0.055
BIN_RIM_Z = 0.07
#: The object counts as lifted once its centre is this far above its resting height (m).
LIFT_HEIGHT = 0.02


class ConveyorSortEnv(EC2CEnv):
    """Grasp a 50 g or 350 g box from a moving conveyor and drop it into the bin for its mass.

    ## Description
    A single ARX-R5-like arm (position servos with finite gains, 90 % gravity compensation and
    30 ms command latency by default) faces a conveyor that runs along its base y axis at
    x = 0.32 m, from its left (+y) to its right (-y), at ``conveyor_speed`` (default 8 cm/s).
    Each episode one box (40 x 35 x 50 mm) arrives on the belt; it weighs 50 g or 350 g
    (``object_masses``, drawn with equal probability per episode) and looks exactly the same
    either way. The arm must grasp the moving box (the gripper commanded narrower than the box,
    so that the servo clamps it), lift it and drop it into the bin for its mass: the **light
    bin** (blue, at (0.48, +0.12) m, the robot's left) or the **heavy bin** (red, at
    (0.48, -0.12) m, its right). Nothing in the observation reveals the mass except the arm's own
    response: the heavier box makes the execution sag further below the command while it is
    lifted (the paper's vertical mismatch peak, ``info["mismatch"][2]``).

    The conveyor is physical: the belt surface is a 1.6 m slab on a slide joint driven by a stiff
    velocity actuator (``belt_drive``); the box rests on it and is carried by friction alone, so
    it moves with the belt while it lies on it and stops being carried once it is lifted.

    ## Action Space
    ``Box(7,)`` float64: the commanded TCP pose in the arm's base frame,
    ``[x, y, z, roll, pitch, yaw, gripper_width]`` (m, rad, m). Roll-pitch-yaw is extrinsic XYZ;
    the identity orientation points the gripper straight down with the fingers opening along y
    (along the belt). Commands outside the workspace (``ec2c_gym.constants.WORKSPACE_LOW/HIGH``)
    are clipped and flagged in ``info["command_clipped"]``. Non-finite or wrongly shaped actions
    raise ``ValueError``. The belt is not commanded: it runs at ``conveyor_speed``.

    ## Observation Space
    A ``Dict``: ``execution`` and/or ``command`` (``(obs_history, 7)``, as ``obs_mode`` selects),
    ``state`` (the window flattened per tick in the paper's order ``[E, C]``),
    ``task_state`` (16: box position (3) and quaternion w,x,y,z (4), box linear velocity (3),
    light-bin centre (3), heavy-bin centre (3); 0.5 mm Gaussian noise on the position and 2 mm/s
    on the velocity; never the mass) and, with ``cameras``, ``images`` (uint8 RGB; the box is
    rendered identically whatever its mass). The paper uses ``obs_history=9`` for this task.

    ## Rewards
    Dense, in stages: before the box is lifted, ``-2 * distance(TCP, box centre)`` plus 1 while
    both fingers touch the box; once lifted, ``2 + 10 * min(lift height, 0.1 m)
    - 2 * horizontal distance(box, correct bin)``; plus 5 when the box lies in a bin and another
    10 when it is the correct one (success).

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, pointing down, gripper
    20 mm open). The box rests on the belt with its centre uniform in y in [0.14, 0.22] m and in
    x in 0.32 +- 0.01 m, moving with the belt. Its mass is one of ``object_masses`` with equal
    probability (``reset(options={"heavy": True})`` forces the heavy one; the rest of the scene is
    drawn as for the same seed either way).

    ## Episode End
    Terminated on success: the box lies inside the correct bin (below its rim, not held by the
    gripper). Truncated after 10 s (600 steps, registered ``max_episode_steps``) or when the
    physics becomes unstable (``info["physics_unstable"]``).

    ``info["stages"]`` scores the paper's Table 4: ``grasped`` (Grasp: the box is lifted at least
    2 cm off the belt between both fingers), ``placed`` (Place: it lies in either bin) and
    ``sorted`` (Sort: it lies in the bin for its mass; ``is_success``). Later stages imply the
    earlier ones.

    ## Arguments
    The controller and observation knobs of every EC2C env (``obs_mode="EC"``,
    ``obs_history=1``, ``cameras=()``, ``image_size=(96, 96)``, ``task_state=True``,
    ``gain_scale=1.0``, ``gravcomp_scale=0.9``, ``command_delay=0.03`` s,
    ``payload_mass=0.0`` kg, ``render_mode=None``), plus ``conveyor_speed`` (m/s, default 0.08,
    in [0, 0.1]) and ``object_masses`` (kg, ``(light, heavy)``, default ``(0.05, 0.35)``, each in
    [0.01, 1.0], light < heavy).

    ## Version History
    * v0: initial release.
    """

    xml_file: ClassVar[str] = "tasks/conveyor_sort.xml"
    task_state_dim: ClassVar[int] = 16
    episode_s: ClassVar[float] = 10.0
    #: Standard deviations of the task-state noise: position (m) and velocity (m/s).
    perception_noise_m: ClassVar[float] = 0.0005
    velocity_noise_m_s: ClassVar[float] = 0.002

    def __init__(
        self,
        *,
        conveyor_speed: float = 0.08,
        object_masses: tuple[float, float] | list[float] = (0.05, 0.35),
        **kwargs: Any,
    ) -> None:
        self.conveyor_speed = check_number("conveyor_speed", conveyor_speed)
        if not 0.0 <= self.conveyor_speed <= 0.1:
            raise ValueError(f"conveyor_speed must be in [0, 0.1] m/s, got {conveyor_speed}")
        if isinstance(object_masses, (str, bytes)) or not hasattr(object_masses, "__len__"):
            raise ValueError(
                f"object_masses must be a pair (light, heavy) in kg, got {object_masses!r}"
            )
        if len(object_masses) != 2:
            raise ValueError(
                f"object_masses must be a pair (light, heavy) in kg, got {len(object_masses)} "
                "values"
            )
        light = check_number("object_masses[0]", object_masses[0])
        heavy = check_number("object_masses[1]", object_masses[1])
        for name, value in (("light", light), ("heavy", heavy)):
            if not 0.01 <= value <= 1.0:
                raise ValueError(
                    f"object_masses {name} mass must be in [0.01, 1.0] kg, got {value}"
                )
        if not light < heavy:
            raise ValueError(
                f"object_masses must be (light, heavy) with light < heavy, got ({light}, {heavy})"
            )
        self.object_masses = (light, heavy)
        super().__init__(**kwargs)
        m = self.model
        self._obj_body = m.body("object").id
        joint = m.joint("object_free")
        self._obj_qpos = slice(joint.qposadr[0], joint.qposadr[0] + 7)
        self._obj_pos = slice(joint.qposadr[0], joint.qposadr[0] + 3)
        self._obj_qvel = slice(joint.dofadr[0], joint.dofadr[0] + 3)
        belt = m.joint("belt_slide")
        self._belt_qpos = int(belt.qposadr[0])
        self._belt_dof = int(belt.dofadr[0])
        self._belt_act = m.actuator("belt_drive").id
        self._touch_adr = as_slice(
            np.array([m.sensor("object_touch_left").adr[0], m.sensor("object_touch_right").adr[0]])
        )
        self._tcp = self.arms[0].tcp_site
        self._nominal_mass = float(m.body_mass[self._obj_body])
        self._nominal_inertia = m.body_inertia[self._obj_body].copy()
        self._const_data = mujoco.MjData(m)  # scratch for mj_setConst after a mass change
        self._bins = np.array([*LIGHT_BIN, *HEAVY_BIN])
        self.heavy = False
        self.object_mass = self._nominal_mass
        self._options: dict[str, Any] = {}

    # ------------------------------------------------------------------ reset
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """As :meth:`EC2CEnv.reset`; ``options={"heavy": bool}`` forces the object's mass."""
        options = dict(options or {})
        if "heavy" in options and not isinstance(options["heavy"], (bool, np.bool_)):
            raise ValueError(f"options['heavy'] must be a bool, got {options['heavy']!r}")
        self._options = options
        return super().reset(seed=seed, options=options)

    def _set_object_mass(self, mass: float) -> None:
        # From the nominal values, never from the last episode's (DESIGN.md section 7); the
        # derived constants (inverse weights that scale contact softness, subtree masses) are
        # recomputed so that a heavy box rests on the belt exactly as a light one does.
        m = self.model
        if m.body_mass[self._obj_body] == mass:
            return
        m.body_mass[self._obj_body] = mass
        m.body_inertia[self._obj_body] = self._nominal_inertia * (mass / self._nominal_mass)
        mujoco.mj_setConst(m, self._const_data)

    def _reset_task(self, rng: np.random.Generator) -> None:
        d = self.data
        heavy = bool(rng.integers(2))
        y0 = rng.uniform(*START_Y_RANGE)
        x0 = BELT_X + rng.uniform(-LATERAL_RANGE, LATERAL_RANGE)
        if "heavy" in self._options:
            heavy = bool(self._options["heavy"])
        self.heavy = heavy
        self.object_mass = self.object_masses[1] if heavy else self.object_masses[0]
        self._set_object_mass(self.object_mass)
        # Belt and box move together from the first tick: no slip at the start.
        v = -self.conveyor_speed
        d.qpos[self._belt_qpos] = 0.0
        d.qvel[self._belt_dof] = v
        d.ctrl[self._belt_act] = v
        d.qpos[self._obj_qpos] = (x0, y0, OBJECT_REST_Z, 1.0, 0.0, 0.0, 0.0)
        d.qvel[self._obj_qvel] = (0.0, v, 0.0)
        # Perception noise for the whole episode, drawn once (one draw per tick is slow).
        steps = self.episode_steps
        noise = np.zeros((steps + 1, self.task_state_dim))
        noise[:, :3] = rng.normal(0.0, self.perception_noise_m, (steps + 1, 3))
        noise[:, 7:10] = rng.normal(0.0, self.velocity_noise_m_s, (steps + 1, 3))
        self._noise = noise
        self._tick = 0

    # ------------------------------------------------------------------ geometry
    def object_position(self) -> np.ndarray:
        """True position of the box's centre (m, base frame)."""
        return self.data.qpos[self._obj_pos].copy()

    def object_velocity(self) -> np.ndarray:
        """True linear velocity of the box's centre (m/s, base frame)."""
        return self.data.qvel[self._obj_qvel].copy()

    def belt_velocity(self) -> float:
        """Velocity of the belt surface along y (m/s; negative: toward the robot's right)."""
        return float(self.data.qvel[self._belt_dof])

    def target_bin(self) -> np.ndarray:
        """Centre (x, y, floor z) of the bin this episode's box belongs in (privileged)."""
        return np.array(HEAVY_BIN if self.heavy else LIGHT_BIN)

    def _evaluate(self) -> tuple[dict[str, bool], bool, float]:
        d = self.data
        x, y, z = d.qpos[self._obj_pos].tolist()
        left, right = d.sensordata[self._touch_adr].tolist()
        touching = left > 0 and right > 0
        lift = z - OBJECT_REST_Z
        lifted = touching and lift > LIFT_HEIGHT
        in_bin = z < BIN_RIM_Z and not touching
        in_light = (
            in_bin
            and abs(x - LIGHT_BIN[0]) < BIN_INNER_HALF
            and abs(y - LIGHT_BIN[1]) < BIN_INNER_HALF
        )
        in_heavy = (
            in_bin
            and abs(x - HEAVY_BIN[0]) < BIN_INNER_HALF
            and abs(y - HEAVY_BIN[1]) < BIN_INNER_HALF
        )
        placed = in_light or in_heavy
        sorted_ = in_heavy if self.heavy else in_light
        target = HEAVY_BIN if self.heavy else LIGHT_BIN
        if lifted:
            reward = 2.0 + 10.0 * min(lift, 0.1)
            reward -= 2.0 * math.hypot(x - target[0], y - target[1])
        else:
            tx, ty, tz = d.site_xpos[self._tcp].tolist()
            reward = -2.0 * math.sqrt((tx - x) ** 2 + (ty - y) ** 2 + (tz - z) ** 2)
            reward += 1.0 if touching else 0.0
        reward += (5.0 if placed else 0.0) + (10.0 if sorted_ else 0.0)
        stages = {"grasped": lifted or placed, "placed": placed, "sorted": sorted_}
        return stages, sorted_, reward

    def _task_state(self) -> np.ndarray:
        d = self.data
        state = np.concatenate((d.qpos[self._obj_qpos], d.qvel[self._obj_qvel], self._bins))
        state += self._noise[self._tick % len(self._noise)]
        self._tick += 1
        return state
