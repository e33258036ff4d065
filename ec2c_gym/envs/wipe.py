"""Surface wiping (the paper's Surface Wiping): erase ink from an unsecured microwave body."""

from __future__ import annotations

import math
from typing import ClassVar

import mujoco
import numpy as np

from ec2c_gym.config import check_number
from ec2c_gym.envs.base import EC2CEnv

#: Nominal microwave position (m, base frame) and the half-ranges of its randomisation (m, rad).
MICROWAVE_XY = np.array([0.37, 0.0])
MICROWAVE_RANGE = np.array([0.015, 0.03])
MICROWAVE_YAW_RANGE = 0.15
#: Height of the microwave's top above its base frame, i.e. above the table (m).
TOP_Z = 0.125
#: Half sizes (m) of the wiper pad's face, along the wiper's x and y axes.
PAD_HALF = (0.02, 0.025)
#: Distance (m) from the TCP down to the pad's face.
PAD_DROP = 0.046
#: Ink patch: 6 x 8 cells of 15 mm; centre and half sizes (m) in the microwave's frame.
CELL_PITCH = 0.015
PATCH_CENTRE = (-0.03, 0.0)
PATCH_HALF = (0.045, 0.06)
#: A cell is erased only while the pad presses on the top with at least this normal force (N)
#: and slides over it at least this fast (m/s, relative to the top).
ERASE_FORCE_N = 10.0
SLIDE_SPEED = 0.01
#: Where the episode starts: the TCP in front of and above the microwave, pointing down (m).
READY_TCP = (0.20, 0.0, 0.23)
#: The body counts as pushed away (failure, terminated) beyond this displacement (m).
PUSH_LIMIT_M = 0.03


class WipeEnv(EC2CEnv):
    """Erase ink marks from the top of an unsecured microwave body with a held wiper.

    ## Description
    A single ARX-R5-like arm holds a wiper (a handle between its fingers and a 40 x 50 mm
    sponge pad 46 mm below the TCP). Ink marks cover part of a 90 x 120 mm patch of the top of a
    compact 3.5 kg microwave body (0.24 x 0.36 x 0.12 m) that stands free on the table (plastic
    feet, friction 0.3: about 10 N sideways, plus 0.3 times any downward push, makes it slide).
    A mark cell (15 mm) is erased only where the pad slides over it (at least 10 mm/s relative
    to the top) while pressing on the top with a normal force of at least 10 N
    (``ERASE_FORCE_N``), measured from the pad's contact (``wipe_pad_contact`` sensor, net
    force along the top's normal). The threshold sits just above what the servo's gravity sag
    alone produces: a pad commanded exactly at the surface presses with about 3 N at rest and
    up to 9 N in stick-slip transients while it slides, and erases nothing. The command must go
    below the surface (the paper's press-then-move strategy) so that the servo's offset
    produces the force: about 1 N per millimetre of vertical mismatch. The pad's friction (0.6)
    drags the body along when the pad presses harder than about 35 N: pushed more than 30 mm,
    the episode fails.

    The wiper is welded to the TCP (a stiff weld constraint created with the scene), not
    grasped: grasping is not what this task tests (Plug and Toss do), and a firmly held sponge
    does not slip or rotate in the hand of the paper's operator. Its 100 g are unknown to the
    servo's gravity compensation, like a payload. The weld carries the pad's load;
    ``info["tcp_wrench"]`` includes the wiper's contacts through the scene's ``tool_contact``
    sensor, and :meth:`pad_force` gives the pad's contact force alone.

    ## Action Space
    ``Box(7,)`` float64: the commanded TCP pose in the arm's base frame,
    ``[x, y, z, roll, pitch, yaw, gripper_width]`` (m, rad, m), as in every EC2C env. The
    gripper width only moves the fingers (they do not collide with the welded wiper).

    ## Observation Space
    A ``Dict``: ``execution`` and/or ``command`` (``(obs_history, 7)``), ``state`` (flattened
    ``[E, C]``), ``task_state`` (10: microwave position (3) and quaternion w,x,y,z (4), centroid
    x, y of the remaining ink in the base frame (2; the patch centre once all is erased), the
    fraction of ink remaining (1); 0.5 mm Gaussian noise on positions, drawn once per episode
    for every tick) and, with ``cameras``, ``images`` (the ink cells are visible, erased cells
    vanish).

    ## Rewards
    Dense: ``5 * fraction_erased``, plus 1 while pressing with at least 10 N, minus
    ``distance(pad, remaining-ink centroid)``, minus ``10 * displacement`` of the body (m), plus
    10 on strict success.

    ## Starting State
    The arm holding the wiper with the TCP at ``(0.20, 0.0, 0.23)`` m, pointing down, in front of
    and above the microwave (not the ``home`` keyframe, whose wiper would be inside the body;
    the command is initialised there). The microwave body at ``(0.37, 0.0) +- (0.015, 0.03)`` m
    with a yaw uniform in +-0.15 rad; 2 to 4 round ink blots (radius 15 to 30 mm, uniform over
    the patch) mark between 4 and all 48 cells; its top is at z = 0.125 m.

    ## Episode End
    Terminated on strict success (every marked cell erased) or on failure (the body's centre
    moved more than 30 mm on the table: ``info["stages"]["pushed_away"]``). Truncated after 25 s
    (1500 steps) or on a physics instability. ``info["stages"]``: ``pressing`` (pad normal force
    at least 10 N now), ``effective`` (residue below 50 %), ``strict`` (100 % erased),
    ``pushed_away``; ``is_success`` is strict (and not pushed away). :meth:`fraction_erased` and
    :meth:`displacement` give the scores.

    ## Arguments
    The controller and observation knobs of every EC2C env (``obs_mode``, ``obs_history``,
    ``cameras``, ``image_size``, ``task_state``, ``gain_scale``, ``gravcomp_scale``,
    ``command_delay``, ``payload_mass``, ``render_mode``...), plus ``microwave_mass`` (kg,
    default 3.5, in [1, 10]) and ``wiper_mass`` (kg, default 0.1, in [0.02, 0.5]).

    ## Version History
    * v0: initial release.
    """

    xml_file: ClassVar[str] = "tasks/wipe.xml"
    task_state_dim: ClassVar[int] = 10
    episode_s: ClassVar[float] = 25.0
    #: Standard deviation (m) of the task-state's position noise.
    perception_noise_m: ClassVar[float] = 0.0005

    def __init__(self, *, microwave_mass: float = 3.5, wiper_mass: float = 0.1, **kwargs) -> None:
        self.microwave_mass = check_number("microwave_mass", microwave_mass)
        if not 1.0 <= self.microwave_mass <= 10.0:
            raise ValueError(f"microwave_mass must be in [1, 10] kg, got {microwave_mass}")
        self.wiper_mass = check_number("wiper_mass", wiper_mass)
        if not 0.02 <= self.wiper_mass <= 0.5:
            raise ValueError(f"wiper_mass must be in [0.02, 0.5] kg, got {wiper_mass}")
        super().__init__(**kwargs)
        m = self.model
        self._mw_body = m.body("microwave_body").id
        joint = m.joint("microwave_free")
        self._mw_qpos = slice(joint.qposadr[0], joint.qposadr[0] + 7)
        joint = m.joint("wiper_free")
        self._wiper_qpos = slice(joint.qposadr[0], joint.qposadr[0] + 7)
        self._wiper_qvel = slice(joint.dofadr[0], joint.dofadr[0] + 6)
        self._pad = m.geom("wiper_pad").id
        self._tcp = self.arms[0].tcp_site
        self._pad_adr = int(m.sensor("wipe_pad_contact").adr[0])
        arm = self.arms[0]
        home = m.key("home").qpos[arm.qpos_adr]
        q, ok, _, _ = arm.kinematics.ik(np.array([*READY_TCP, 0.0, 0.0, 0.0]), home)
        if not ok:  # pragma: no cover - a fixed, reachable pose
            raise RuntimeError("wipe: the ready pose is unreachable")
        self._ready_q = q
        names = [m.geom(i).name for i in range(m.ngeom)]
        self._ink = np.array([i for i, n in enumerate(names) if n.startswith("ink_cell")])
        self._cell_x = m.geom_pos[self._ink, 0].copy()
        self._cell_y = m.geom_pos[self._ink, 1].copy()
        self._cells = np.stack((self._cell_x, self._cell_y))
        self._pad_half = np.array(PAD_HALF)[:, None]
        self._marks = np.zeros(len(self._ink), dtype=bool)
        self._remaining = self._marks.copy()
        self._n_marks = self._n_left = 0
        self._pushed = False

    def _configure_task(self) -> None:
        m = self.model
        # From the nominal (XML) values, once: masses never compound across resets.
        for body, mass in (("microwave_body", self.microwave_mass), ("wiper", self.wiper_mass)):
            i = m.body(body).id
            scale = mass / m.body_mass[i]
            m.body_mass[i] = mass
            m.body_inertia[i] *= scale

    def _reset_task(self, rng: np.random.Generator) -> None:
        m, d = self.model, self.data
        xy = MICROWAVE_XY + rng.uniform(-MICROWAVE_RANGE, MICROWAVE_RANGE)
        yaw = rng.uniform(-MICROWAVE_YAW_RANGE, MICROWAVE_YAW_RANGE)
        d.qpos[self._mw_qpos] = (xy[0], xy[1], 0.0, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        # The arm starts in front of and above the microwave (the home pose's wiper would be
        # inside the body), holding the wiper: at the TCP's pose in that configuration.
        arm = self.arms[0]
        d.qpos[arm.qpos_adr] = self._ready_q
        d.ctrl[arm.arm_actuators] = self._ready_q
        mujoco.mj_kinematics(m, d)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, d.site_xmat[self._tcp])
        d.qpos[self._wiper_qpos] = np.concatenate((d.site_xpos[self._tcp], quat))
        d.qvel[self._wiper_qvel] = 0.0
        # Ink: 2-4 round blots over the patch.
        marks = np.zeros(len(self._ink), dtype=bool)
        while marks.sum() < 4:
            for _ in range(rng.integers(2, 5)):
                cx = PATCH_CENTRE[0] + rng.uniform(-PATCH_HALF[0], PATCH_HALF[0])
                cy = PATCH_CENTRE[1] + rng.uniform(-PATCH_HALF[1], PATCH_HALF[1])
                r = rng.uniform(0.015, 0.03)
                marks |= (self._cell_x - cx) ** 2 + (self._cell_y - cy) ** 2 < r * r
        self._marks = marks
        self._remaining = marks.copy()
        self._n_marks = self._n_left = int(marks.sum())
        m.geom_rgba[self._ink, 3] = marks.astype(float)
        self._update_centroid()
        self._pushed = False
        self._prev_pad: tuple[float, float] | None = None
        steps = self.episode_steps
        self._noise = rng.normal(0.0, self.perception_noise_m, (steps + 1, 5))
        self._tick = 0

    def _after_forward(self) -> None:
        self._start = self.data.xpos[self._mw_body, :2].tolist()

    # ------------------------------------------------------------------ scores
    def fraction_erased(self) -> float:
        """Fraction of the episode's ink cells erased so far."""
        return 1.0 - self._n_left / self._n_marks

    def displacement(self) -> float:
        """Distance (m) the microwave body has moved on the table since the reset."""
        x, y = self.data.xpos[self._mw_body, :2].tolist()
        return math.hypot(x - self._start[0], y - self._start[1])

    def pad_force(self) -> np.ndarray:
        """Net contact force (N, base frame) of the microwave's top on the pad (up = +z)."""
        return -self.data.sensordata[self._pad_adr + 1 : self._pad_adr + 4]

    def marks(self) -> np.ndarray:
        """Which ink cells were marked at reset (bool, cell order of the MJCF)."""
        return self._marks.copy()

    def remaining(self) -> np.ndarray:
        """Which marked ink cells are still there (bool)."""
        return self._remaining.copy()

    def cell_positions(self) -> np.ndarray:
        """Centres (n, 3) of the ink cells now (m, base frame)."""
        return self.data.geom_xpos[self._ink].copy()

    def _update_centroid(self) -> None:
        if self._n_left:
            self._centroid = (
                float(self._cell_x[self._remaining].mean()),
                float(self._cell_y[self._remaining].mean()),
            )
        else:
            self._centroid = PATCH_CENTRE

    def _evaluate(self) -> tuple[dict[str, bool], bool, float]:
        d = self.data
        cx, cy, cz = d.xpos[self._mw_body].tolist()
        r = d.xmat[self._mw_body].tolist()
        px, py, pz = d.geom_xpos[self._pad].tolist()
        # Pad centre in the microwave's frame (R^T (p - c)).
        dx, dy, dz = px - cx, py - cy, pz - cz
        u = r[0] * dx + r[3] * dy + r[6] * dz
        v = r[1] * dx + r[4] * dy + r[7] * dz
        adr = self._pad_adr
        found, fx, fy, fz = d.sensordata[adr : adr + 4].tolist()
        # Normal force: the net force along the top's normal (the body's z axis).
        normal = abs(r[2] * fx + r[5] * fy + r[8] * fz) if found else 0.0
        pressing = normal >= ERASE_FORCE_N
        prev = self._prev_pad
        self._prev_pad = (u, v)
        if pressing and self._n_left and prev is not None:
            step = math.hypot(u - prev[0], v - prev[1])
            if step >= SLIDE_SPEED * self.control_dt:
                self._erase(u, v)
        fraction = 1.0 - self._n_left / self._n_marks
        shift = math.hypot(cx - self._start[0], cy - self._start[1])
        self._pushed = self._pushed or shift > PUSH_LIMIT_M
        strict = self._n_left == 0
        success = strict and not self._pushed
        gu, gv = self._centroid
        reward = 5.0 * fraction + (1.0 if pressing else 0.0) - 10.0 * shift
        reward -= math.hypot(u - gu, v - gv)
        reward += 10.0 if success else 0.0
        stages = {
            "pressing": pressing,
            "effective": fraction > 0.5,
            "strict": strict,
            "pushed_away": self._pushed,
        }
        return stages, success, reward

    def _erase(self, u: float, v: float) -> None:
        # The pad's x axis in the microwave's frame gives their relative yaw.
        g = self.data.geom_xmat[self._pad].tolist()
        r = self.data.xmat[self._mw_body].tolist()
        c = r[0] * g[0] + r[3] * g[3] + r[6] * g[6]
        s = r[1] * g[0] + r[4] * g[3] + r[7] * g[6]
        # Cell centres in the pad's frame, tested against the pad's face in one pass.
        local = np.array(((c, s), (-s, c))) @ (self._cells - np.array(((u,), (v,))))
        hit = (np.abs(local) < self._pad_half).all(axis=0) & self._remaining
        n = int(np.count_nonzero(hit))
        if n:
            self._remaining &= ~hit
            self._n_left -= n
            self.model.geom_rgba[self._ink[hit], 3] = 0.0
            self._update_centroid()

    def _task_state(self) -> np.ndarray:
        d = self.data
        noise = self._noise[self._tick % len(self._noise)]
        self._tick += 1
        cx, cy, _ = d.xpos[self._mw_body].tolist()
        r = d.xmat[self._mw_body].tolist()
        gu, gv = self._centroid
        state = np.empty(10)
        state[:7] = d.qpos[self._mw_qpos]
        state[7] = cx + r[0] * gu + r[1] * gv + r[2] * TOP_Z
        state[8] = cy + r[3] * gu + r[4] * gv + r[5] * TOP_Z
        state[9] = self._n_left / self._n_marks
        state[:3] += noise[:3]
        state[7:9] += noise[3:]
        return state

    def _failed(self) -> bool:
        return self._pushed
