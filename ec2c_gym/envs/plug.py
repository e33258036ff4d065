"""Two-prong plug insertion, clear and blind (the paper's Plug (Clear) / Plug (Blind))."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ec2c_gym.config import check_number
from ec2c_gym.envs.base import EC2CEnv, as_slice

#: Nominal socket and holder positions (m, base frame) before randomisation.
SOCKET_XY = np.array([0.32, -0.08])
HOLDER_XY = np.array([0.28, 0.10])
#: Height of the plug's centre when it rests in its holder (m).
PLUG_REST_Z = 0.042
#: Faceplate top height (m) and half-width of a hole (m) in the socket frame.
FACEPLATE_Z = 0.06
HOLE_HALF_WIDTH = 0.0025
#: Prong tips must be this far below the faceplate top for success (m); full insertion is 16 mm.
INSERT_DEPTH = 0.012


class PlugEnv(EC2CEnv):
    """Grasp a two-prong plug from its holder and insert it into a tight socket.

    ## Description
    A single ARX-R5-like arm (position servos with finite gains, 90 % gravity compensation and
    30 ms command latency by default) must pick a 40 g plug out of a holder on the table and
    insert both of its 4 mm square prongs into the 5 mm square holes of a socket faceplate
    (0.5 mm clearance per side). The plug only stays in the fingers if the gripper is commanded
    narrower than the plug (the clamping force comes from that offset), and the prongs only go
    in if the command is pushed beyond the socket floor: the paper's force-producing command
    offsets. ``EC2C-PlugBlind`` gives the plug a wide flange that covers the holes near the
    faceplate, and from then on the task-state's hole position is off by a few millimetres.

    ## Action Space
    ``Box(7,)`` float64: the commanded TCP pose in the arm's base frame,
    ``[x, y, z, roll, pitch, yaw, gripper_width]`` (m, rad, m). Roll-pitch-yaw is extrinsic XYZ;
    the identity orientation points the gripper straight down with the fingers opening along y.
    Commands outside the workspace (``ec2c_gym.constants.WORKSPACE_LOW/HIGH``) are clipped and
    flagged in ``info["command_clipped"]``. Non-finite or wrongly shaped actions raise
    ``ValueError``.

    ## Observation Space
    A ``Dict``: ``execution`` and/or ``command`` (``(obs_history, 7)``, as ``obs_mode`` selects),
    ``state`` (the window flattened per tick in the paper's order ``[E, C]``),
    ``task_state`` (11: plug position (3) and quaternion w,x,y,z (4), hole-pair centre (3) and
    the socket's yaw (1, 5 mrad noise), with
    0.5 mm Gaussian noise on positions; in PlugBlind the hole centre carries a per-episode error
    of 2-4 mm once a prong tip is within 2 cm of the faceplate) and, with ``cameras``,
    ``images`` (uint8 RGB).

    ## Rewards
    Dense: ``-10 * distance(prong-tip centre, hole centre above the faceplate)``, plus 1 while
    the plug is grasped, plus 50 times the insertion depth in metres of the shallower prong
    (clipped at 0), plus 10 on success.

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, pointing down, gripper
    20 mm open). Socket centre uniform in ``(0.32, -0.08) +- socket_range`` (m) and its yaw in
    ``+- socket_yaw_range`` (rad, the holes turn with it); holder and plug
    uniform in ``(0.28, 0.10) +- 0.02`` m.

    ## Episode End
    Terminated on success: both prong tips at least 12 mm below the faceplate top and inside
    their holes. Truncated after 15 s (900 steps, registered ``max_episode_steps``) or when the
    physics becomes unstable (``info["physics_unstable"]``).

    ## Arguments
    The controller and observation knobs of every EC2C env (``obs_mode="EC"``,
    ``obs_history=1``, ``cameras=()``, ``image_size=(96, 96)``, ``task_state=True``,
    ``gain_scale=1.0``, ``gravcomp_scale=0.9``, ``command_delay=0.03`` s,
    ``payload_mass=0.0`` kg, ``render_mode=None``), plus ``plug_mass`` (kg, default 0.04) and
    ``socket_range`` (m, default 0.03) and ``socket_yaw_range`` (rad, default 0.35).

    ## Version History
    * v0: initial release.
    """

    xml_file: ClassVar[str] = "tasks/plug_clear.xml"
    task_state_dim: ClassVar[int] = 11
    episode_s: ClassVar[float] = 15.0
    blind: ClassVar[bool] = False
    #: Magnitude range (m) of PlugBlind's per-episode hole-position error.
    blind_error_m: ClassVar[tuple[float, float]] = (0.002, 0.004)
    #: Distance (m) of a prong tip above the faceplate within which PlugBlind's error applies.
    blind_radius_m: ClassVar[float] = 0.02
    #: Standard deviation (m) of the task-state's position noise.
    perception_noise_m: ClassVar[float] = 0.0005
    #: Standard deviation (rad) of the task-state's socket-yaw noise.
    perception_noise_rad: ClassVar[float] = 0.005

    def __init__(
        self,
        *,
        plug_mass: float = 0.04,
        socket_range: float = 0.03,
        socket_yaw_range: float = 0.35,
        **kwargs,
    ) -> None:
        self.plug_mass = check_number("plug_mass", plug_mass)
        if not 0.005 <= self.plug_mass <= 0.5:
            raise ValueError(f"plug_mass must be in [0.005, 0.5] kg, got {plug_mass}")
        self.socket_range = check_number("socket_range", socket_range)
        if not 0.0 <= self.socket_range <= 0.06:
            raise ValueError(f"socket_range must be in [0, 0.06] m, got {socket_range}")
        self.socket_yaw_range = check_number("socket_yaw_range", socket_yaw_range)
        if not 0.0 <= self.socket_yaw_range <= 0.8:
            raise ValueError(f"socket_yaw_range must be in [0, 0.8] rad, got {socket_yaw_range}")
        super().__init__(**kwargs)
        m = self.model
        self._socket_mocap = m.body("socket").mocapid[0]
        self._holder_mocap = m.body("plug_holder").mocapid[0]
        plug_joint = m.joint("plug_free")
        self._plug_qpos = slice(plug_joint.qposadr[0], plug_joint.qposadr[0] + 7)
        self._plug_body = m.body("plug").id
        self._tips = as_slice(
            np.array([m.site("prong_tip_neg_x").id, m.site("prong_tip_pos_x").id])
        )
        self._holes = np.array([m.site("hole_neg_x").id, m.site("hole_pos_x").id])
        self._touch_adr = as_slice(
            np.array([m.sensor("plug_touch_left").adr[0], m.sensor("plug_touch_right").adr[0]])
        )
        self._blind_error = np.zeros(3)

    def _configure_task(self) -> None:
        m = self.model
        body = m.body("plug").id
        scale = self.plug_mass / m.body_mass[body]
        m.body_mass[body] = self.plug_mass
        m.body_inertia[body] *= scale

    def _reset_task(self, rng: np.random.Generator) -> None:
        d = self.data
        socket = SOCKET_XY + rng.uniform(-self.socket_range, self.socket_range, 2)
        holder = HOLDER_XY + rng.uniform(-0.02, 0.02, 2)
        d.mocap_pos[self._socket_mocap, :2] = socket
        d.mocap_pos[self._holder_mocap, :2] = holder
        d.qpos[self._plug_qpos] = (holder[0], holder[1], PLUG_REST_Z, 1.0, 0.0, 0.0, 0.0)
        angle = rng.uniform(-np.pi, np.pi)
        self._blind_error = rng.uniform(*self.blind_error_m) * np.array(
            [np.cos(angle), np.sin(angle), 0.0]
        )
        self._start_z = PLUG_REST_Z
        # Perception noise for the whole episode, drawn once (one draw per tick is slow).
        steps = self.episode_steps
        noise = rng.normal(0.0, self.perception_noise_m, (steps + 1, 11))
        noise[:, 3:7] = 0.0  # the quaternion is exact
        noise[:, 10] *= self.perception_noise_rad / self.perception_noise_m
        self._noise = noise
        self._tick = 0
        # Drawn last, so that the positions above are those of the same seed without yaw.
        self.socket_yaw = float(rng.uniform(-self.socket_yaw_range, self.socket_yaw_range))
        half = 0.5 * self.socket_yaw
        d.mocap_quat[self._socket_mocap] = (math.cos(half), 0.0, 0.0, math.sin(half))
        self._yaw_cs = (math.cos(self.socket_yaw), math.sin(self.socket_yaw))

    def _after_forward(self) -> None:
        # The socket is fixed during an episode: its hole positions are read once.
        self._hole_xyz = self.data.site_xpos[self._holes].tolist()
        self._hole_centre = self.data.site_xpos[self._holes].mean(axis=0)
        self._tip_height = float(self.prong_tips()[:, 2].min() - self._hole_centre[2])

    # ------------------------------------------------------------------ geometry
    def hole_centre(self) -> np.ndarray:
        """True centre of the two holes at faceplate height (m, base frame)."""
        return self._hole_centre.copy()

    def prong_tips(self) -> np.ndarray:
        """Positions (2, 3) of the two prong tips (m)."""
        return self.data.site_xpos[self._tips]

    def insertion_depths(self) -> tuple[float, float]:
        """Depth (m) below the faceplate top of each prong tip that is inside its hole.

        A tip outside its hole's footprint counts as depth 0. The plug is symmetric, so the
        better of the two prong-to-hole pairings is used.
        """
        return _insertion_depths(
            self.data.site_xpos[self._tips].tolist(), self._hole_xyz, self._yaw_cs
        )

    def _evaluate(self) -> tuple[dict[str, bool], bool, float]:
        d = self.data
        left, right = d.sensordata[self._touch_adr].tolist()
        touching = left > 0 and right > 0
        grasped = touching and d.xpos[self._plug_body, 2] > self._start_z + 0.01
        tips = d.site_xpos[self._tips].tolist()
        holes = self._hole_xyz
        depth = min(_insertion_depths(tips, holes, self._yaw_cs))
        inserted = depth >= INSERT_DEPTH
        # Prong-tip centre relative to the hole centre 2 mm above the faceplate.
        dx = 0.5 * (tips[0][0] + tips[1][0] - holes[0][0] - holes[1][0])
        dy = 0.5 * (tips[0][1] + tips[1][1] - holes[0][1] - holes[1][1])
        dz = 0.5 * (tips[0][2] + tips[1][2] - holes[0][2] - holes[1][2]) - 0.002
        height = max(tips[0][2], tips[1][2]) - holes[0][2]
        # Lowest tip above the faceplate, for the blind task-state (evaluated before it).
        self._tip_height = min(tips[0][2], tips[1][2]) - holes[0][2]
        aligned = inserted or (math.hypot(dx, dy) < HOLE_HALF_WIDTH and height < 0.005)
        reward = -10.0 * math.sqrt(dx * dx + dy * dy + dz * dz)
        reward += (1.0 if touching else 0.0) + 50.0 * max(depth, 0.0)
        reward += 10.0 if inserted else 0.0
        stages = {"grasped": grasped or inserted, "aligned": aligned, "inserted": inserted}
        return stages, inserted, reward

    def _task_state(self) -> np.ndarray:
        d = self.data
        hole = self._hole_centre
        if self.blind and self._tip_height < self.blind_radius_m:
            hole = hole + self._blind_error
        state = np.concatenate((d.qpos[self._plug_qpos], hole, (self.socket_yaw,)))
        state += self._noise[self._tick % len(self._noise)]
        self._tick += 1
        return state


def _insertion_depths(tips: list, holes: list, yaw_cs: tuple[float, float]) -> tuple[float, float]:
    """Depth of each tip below its hole's top, 0 outside the hole; the better pairing wins.

    The lateral test is in the socket's frame (the square holes turn with its yaw).
    """
    best = (0.0, 0.0)
    (t0, t1), w, (c, s) = tips, HOLE_HALF_WIDTH, yaw_cs

    def depth(t: list, h: list) -> float:
        dx, dy = t[0] - h[0], t[1] - h[1]
        inside = abs(c * dx + s * dy) < w and abs(c * dy - s * dx) < w
        return h[2] - t[2] if inside else 0.0

    for h0, h1 in ((holes[0], holes[1]), (holes[1], holes[0])):
        d0, d1 = depth(t0, h0), depth(t1, h1)
        if min(d0, d1) > min(best):
            best = (d0, d1)
    return best


class PlugClearEnv(PlugEnv):
    __doc__ = PlugEnv.__doc__


class PlugBlindEnv(PlugEnv):
    __doc__ = PlugEnv.__doc__
    xml_file: ClassVar[str] = "tasks/plug_blind.xml"
    blind: ClassVar[bool] = True
