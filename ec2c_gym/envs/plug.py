"""Two-prong plug insertion, clear and blind (the paper's Plug (Clear) / Plug (Blind))."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ec2c_gym.config import _check_finite
from ec2c_gym.envs.base import EC2CEnv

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
    ``task_state`` (10: plug position (3) and quaternion w,x,y,z (4), hole-pair centre (3), with
    0.5 mm Gaussian noise on positions; in PlugBlind the hole centre carries a per-episode error
    of 2-4 mm once a prong tip is within 2 cm of the faceplate) and, with ``cameras``,
    ``images`` (uint8 RGB).

    ## Rewards
    Dense: ``-10 * distance(prong-tip centre, hole centre above the faceplate)``, plus 1 while
    the plug is grasped, plus 50 times the insertion depth in metres of the shallower prong
    (clipped at 0), plus 10 on success.

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, pointing down, gripper
    20 mm open). Socket centre uniform in ``(0.32, -0.08) +- socket_range`` (m); holder and plug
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
    ``socket_range`` (m, default 0.03).

    ## Version History
    * v0: initial release.
    """

    xml_file: ClassVar[str] = "tasks/plug_clear.xml"
    task_state_dim: ClassVar[int] = 10
    blind: ClassVar[bool] = False
    #: Magnitude range (m) of PlugBlind's per-episode hole-position error.
    blind_error_m: ClassVar[tuple[float, float]] = (0.002, 0.004)
    #: Distance (m) of a prong tip above the faceplate within which PlugBlind's error applies.
    blind_radius_m: ClassVar[float] = 0.02
    #: Standard deviation (m) of the task-state's position noise.
    perception_noise_m: ClassVar[float] = 0.0005

    def __init__(self, *, plug_mass: float = 0.04, socket_range: float = 0.03, **kwargs) -> None:
        self.plug_mass = _check_finite("plug_mass", plug_mass)
        if not 0.005 <= self.plug_mass <= 0.5:
            raise ValueError(f"plug_mass must be in [0.005, 0.5] kg, got {plug_mass}")
        self.socket_range = _check_finite("socket_range", socket_range)
        if not 0.0 <= self.socket_range <= 0.06:
            raise ValueError(f"socket_range must be in [0, 0.06] m, got {socket_range}")
        super().__init__(**kwargs)
        m = self.model
        self._socket_mocap = m.body("socket").mocapid[0]
        self._holder_mocap = m.body("plug_holder").mocapid[0]
        plug_joint = m.joint("plug_free")
        self._plug_qpos = slice(plug_joint.qposadr[0], plug_joint.qposadr[0] + 7)
        self._plug_body = m.body("plug").id
        self._tips = np.array([m.site("prong_tip_neg_x").id, m.site("prong_tip_pos_x").id])
        self._holes = np.array([m.site("hole_neg_x").id, m.site("hole_pos_x").id])
        self._touch_adr = np.array(
            [m.sensor("plug_touch_left").adr[0], m.sensor("plug_touch_right").adr[0]]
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

    # ------------------------------------------------------------------ geometry
    def hole_centre(self) -> np.ndarray:
        """True centre of the two holes at faceplate height (m, base frame)."""
        return self.data.site_xpos[self._holes].mean(axis=0)

    def prong_tips(self) -> np.ndarray:
        """Positions (2, 3) of the two prong tips (m)."""
        return self.data.site_xpos[self._tips]

    def insertion_depths(self) -> np.ndarray:
        """Depth (m) below the faceplate top of each prong tip that is inside its hole.

        A tip that is outside its hole's footprint counts as depth 0. The plug is symmetric,
        so the better of the two prong-to-hole pairings is used.
        """
        tips, holes = self.prong_tips(), self.data.site_xpos[self._holes]
        best = np.zeros(2)
        for pairing in (holes, holes[::-1]):
            lateral = np.abs(tips[:, :2] - pairing[:, :2]).max(axis=1)
            depth = np.where(lateral < HOLE_HALF_WIDTH, pairing[:, 2] - tips[:, 2], 0.0)
            if depth.min() > best.min():
                best = depth
        return best

    def _evaluate(self) -> tuple[dict[str, bool], bool, float]:
        d = self.data
        touching = bool((d.sensordata[self._touch_adr] > 0).all())
        plug_z = d.xpos[self._plug_body, 2]
        grasped = touching and bool(plug_z > self._start_z + 0.01)
        tips = self.prong_tips()
        holes = self.data.site_xpos[self._holes]
        depths = self.insertion_depths()
        inserted = bool(depths.min() >= INSERT_DEPTH)
        lateral = np.linalg.norm(tips.mean(axis=0)[:2] - holes.mean(axis=0)[:2])
        aligned = inserted or bool(
            lateral < HOLE_HALF_WIDTH and (tips[:, 2] - holes[:, 2]).max() < 0.005
        )
        target = holes.mean(axis=0) + np.array([0.0, 0.0, 0.002])
        dist = float(np.linalg.norm(tips.mean(axis=0) - target))
        reward = -10.0 * dist + (1.0 if touching else 0.0) + 50.0 * max(depths.min(), 0.0)
        reward += 10.0 if inserted else 0.0
        stages = {"grasped": grasped or inserted, "aligned": aligned, "inserted": inserted}
        return stages, inserted, reward

    def _task_state(self) -> np.ndarray:
        d = self.data
        rng = self.np_random
        plug = d.qpos[self._plug_qpos].copy()
        hole = self.hole_centre()
        if self.blind and (self.prong_tips()[:, 2].min() - hole[2]) < self.blind_radius_m:
            hole = hole + self._blind_error
        noise = rng.normal(0.0, self.perception_noise_m, 6)
        return np.concatenate([plug[:3] + noise[:3], plug[3:], hole + noise[3:]])


class PlugClearEnv(PlugEnv):
    __doc__ = PlugEnv.__doc__


class PlugBlindEnv(PlugEnv):
    __doc__ = PlugEnv.__doc__
    xml_file: ClassVar[str] = "tasks/plug_blind.xml"
    blind: ClassVar[bool] = True
