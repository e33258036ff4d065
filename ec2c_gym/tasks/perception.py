"""The camera model of the task state: what each camera gets wrong, and which camera sees what.

Each camera has a per-episode calibration error, a rigid transform of its believed pose (a
rotation and a translation, in the camera frame), that moves everything it sees together, and
every entry a per-frame jitter (:class:`CameraModel`; the values and their reasons:
:data:`CAMERAS`). A task declares which camera sees each task-state entry and what the entry is
in one string, :attr:`ec2c_gym.tasks.base.Task.state_kinds`, parsed and checked at bind time
(:func:`parse_view`). The compiled hooks apply the model at every tick with the cameras' current
poses (``rust/tasks/perception.rs``, where the estimate of each kind is specified); the env draws
the errors from its episode generator at reset (:func:`draw`). Each camera's view ends with the
grippers it sees (kind ``h``), which is what lets an observer cancel its calibration near them
(:meth:`StateView.relative_to_hands`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property
from typing import Any

import mujoco
import numpy as np

from ec2c_gym.robot.checks import check_number

#: The kinds of task-state entry: letter -> (entries in one group, meaning). The compiled view
#: (``rust/tasks/perception.rs``) takes these letters in groups of these sizes and no others
#: (``tests/test_perception.py`` asks it).
KINDS: dict[str, tuple[int, str]] = {
    "p": (3, "a point's x, y, z (m)"),
    "s": (2, "a point's x, y on a surface whose height the hooks give (m)"),
    "q": (4, "an orientation quaternion w, x, y, z"),
    "v": (3, "a linear velocity (m/s)"),
    "z": (1, "an angle about the world z axis (rad)"),
    "j": (1, "a joint's angle between two parts seen together (rad)"),
    "x": (1, "known exactly (a fixture the experimenter placed, a count)"),
    "h": (3, "a gripper as this camera sees it: an arm's TCP x, y, z (m), after the task's own"),
}

#: Calibration values per camera: the rotation (3, rad), then the translation (3, m).
CALIBRATION_DIM = 6


@dataclass(frozen=True)
class CameraModel:
    """One camera's errors, each a standard deviation per axis or per entry.

    Attributes:
        rotation_rad: Per-episode calibration rotation about each camera axis (rad).
        translation_m: Per-episode calibration translation along each camera axis (m).
        position_m: Per-frame jitter of a position coordinate (m).
        quaternion: Per-frame jitter of a quaternion component.
        angle_rad: Per-frame jitter of an angle read from a small feature (rad): a ``z`` entry.
        joint_angle_rad: Per-frame jitter of a joint's angle between two large parts seen
            together (rad): a ``j`` entry (Microwave's door leaf against the oven).
        velocity_m_s: Per-frame jitter of a velocity coordinate (m/s).
    """

    rotation_rad: float
    translation_m: float
    position_m: float
    quaternion: float
    angle_rad: float
    joint_angle_rad: float
    velocity_m_s: float

    def __post_init__(self) -> None:
        limits = {"rotation_rad": 0.1, "translation_m": 0.05, "position_m": 0.05}
        for f in fields(self):
            value = check_number(f.name, getattr(self, f.name))
            high = limits.get(f.name, 1.0)
            if not 0.0 <= value <= high:
                raise ValueError(f"{f.name} must be in [0, {high}], got {value}")
            object.__setattr__(self, f.name, value)

    def jitter(self, kind: str) -> float:
        """The per-frame jitter std of one entry of ``kind`` (a :data:`KINDS` letter)."""
        return {
            "p": self.position_m,
            "s": self.position_m,
            "h": self.position_m,
            "q": self.quaternion,
            "v": self.velocity_m_s,
            "z": self.angle_rad,
            "j": self.joint_angle_rad,
            "x": 0.0,
        }[kind]

    def calibration_std(self) -> np.ndarray:
        """The std of the :data:`CALIBRATION_DIM` calibration values (rotation, translation)."""
        return np.repeat([self.rotation_rad, self.translation_m], 3)


#: The cameras by role: the MJCF camera's name after any arm prefix (``left/wrist`` is a wrist).
CAMERAS: dict[str, CameraModel] = {
    # Fixed to the base (or, in the bimanual scene, to the world), 0.7-0.75 m above the table and
    # behind the arm, looking down at the workspace half a metre to a metre away.
    "head": CameraModel(
        # Extrinsics from a checkerboard half a metre away: corners found to a few tenths of a
        # pixel on a board that fills part of the image leave about half a degree per axis.
        rotation_rad=math.radians(0.5),
        # The same calibration's translation, dominated by the board's distance along the
        # optical axis (read from its apparent size): a few millimetres at half a metre.
        translation_m=0.003,
        # RGB-D depth noise of 1-2 mm per pixel at 0.5-0.8 m (stereo depth error grows with the
        # distance squared); a pose fitted to an object's hundreds of pixels averages it to ~1 mm.
        position_m=0.001,
        # 1 mm of jitter across a 5-cm object (the boxes, cubes and objects it tracks are 3-5 cm)
        # turns it by ~0.02 rad; a quaternion component moves by half the angle.
        quaternion=0.01,
        # The same 0.02 rad for an angle read from a 5-cm edge.
        angle_rad=0.02,
        # The door leaf's angle is read across its 24-cm face: 1 mm over 0.24 m, ~0.004 rad.
        # (First set to the small objects' 0.02 rad; corrected after the v5 ceilings run, whose
        # observation-only Microwave operator aborted every press on that jitter: the value
        # follows the leaf's size, as the comment above had said.)
        joint_angle_rad=0.004,
        # A tracker's velocity: the slope of a line fitted to the last 8 positions at 60 Hz
        # (0.13 s): 1 mm * 60 Hz * sqrt(12 / (8 * 63)) = 9 mm/s.
        velocity_m_s=0.009,
    ),
    # On link6, a few centimetres from the gripper: it moves with the arm, and its error is the
    # hand-eye calibration's, fixed in the camera frame.
    "wrist": CameraModel(
        # Hand-eye calibration (AX = XB over many arm poses) with the board large in the image:
        # the rotation is found to about 0.3 degrees per axis.
        rotation_rad=math.radians(0.3),
        # The camera is within 10 cm of the TCP, so its offset is short and found to ~1 mm.
        translation_m=0.001,
        # At a few centimetres the depth noise (distance squared) is far below the head's; what
        # remains is locating the small features' edges (a tenth of a pixel of a 2-mm prong seen
        # across about 20 pixels): ~0.3 mm.
        position_m=0.0003,
        # 0.3 mm across the 2-cm plug body: ~0.015 rad, half of it in a quaternion component.
        quaternion=0.0075,
        # 0.3 mm across the 44-mm hole marker around the socket's holes (its yaw): ~0.007 rad.
        angle_rad=0.007,
        # No task's joint angle is seen by a wrist; the head's rule at the wrist's jitter over a
        # 24-cm part: 0.3 mm / 0.24 m.
        joint_angle_rad=0.00125,
        # The head's velocity fit at the wrist's jitter: 0.3 mm * 60 Hz * sqrt(12 / 504) = 3 mm/s.
        velocity_m_s=0.003,
    ),
}


def camera_model(name: str) -> CameraModel:
    """The model of the MJCF camera ``name`` (its role is the name after any arm prefix)."""
    role = name.rsplit("/", 1)[-1]
    if role not in CAMERAS:
        raise ValueError(f"camera {name!r}: its role {role!r} is not one of {sorted(CAMERAS)}")
    return CAMERAS[role]


@dataclass(frozen=True)
class StateView:
    """Which camera sees each task-state entry and what it is (:func:`parse_view`)."""

    #: The MJCF names of the cameras, in the order they are first declared (the slots).
    cameras: tuple[str, ...]
    #: One :data:`KINDS` letter per entry.
    kinds: str
    #: The camera slot of each entry.
    slots: tuple[int, ...]

    @cached_property
    def hands(self) -> tuple[tuple[int, int, int], ...]:
        """The hand groups: (first entry, camera slot, arm), the ``k``-th group of a camera
        being arm ``k``'s TCP."""
        out, seen = [], [0] * len(self.cameras)
        at = 0
        while at < len(self.kinds):
            kind, slot = self.kinds[at], self.slots[at]
            if kind == "h":
                out.append((at, slot, seen[slot]))
                seen[slot] += 1
            at += KINDS[kind][0]
        return tuple(out)

    def relative_to_hands(self, state: np.ndarray, tcp: np.ndarray) -> np.ndarray:
        """``state`` with each camera's points and surface points moved by the error of the
        hand that camera sees nearest to them: the seen TCP minus ``tcp[arm]`` (the TCP
        positions from the encoders, world frame, one row per arm). Near the hand the
        calibration's shift then cancels, as in a camera policy's image; what remains is the
        rotation error across the point's distance from the hand, and the jitter of both."""
        out = np.array(state, dtype=np.float64)
        hands = self.hands
        if not hands:
            return out
        seen: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {
            slot: [] for slot in range(len(self.cameras))
        }
        for at, slot, arm in hands:
            seen[slot].append((out[at : at + 3].copy(), out[at : at + 3] - tcp[arm]))
        at = 0
        while at < len(self.kinds):
            kind, slot = self.kinds[at], self.slots[at]
            width = 3 if kind == "p" else 2 if kind == "s" else 0
            if width and seen[slot]:
                point = out[at : at + width]
                _, error = min(seen[slot], key=lambda h: np.linalg.norm(h[0][:width] - point))
                out[at : at + width] -= error[:width]
            at += KINDS[kind][0]
        return out

    @property
    def jitter_std(self) -> np.ndarray:
        """The per-frame jitter std of each entry (0 for the exact ones)."""
        models = [camera_model(c) for c in self.cameras]
        return np.array([models[s].jitter(k) for k, s in zip(self.kinds, self.slots, strict=True)])

    @property
    def calibration_std(self) -> np.ndarray:
        """The (cameras, :data:`CALIBRATION_DIM`) std of the per-episode calibration errors."""
        rows = [camera_model(c).calibration_std() for c in self.cameras]
        return np.array(rows).reshape(len(self.cameras), CALIBRATION_DIM)

    def hooks_config(self, model: mujoco.MjModel) -> dict[str, Any]:
        """The compiled hooks' view keys: the cameras' ids in ``model``, slots, kinds."""
        ids = []
        for name in self.cameras:
            cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            if cam < 0:
                raise ValueError(f"the task state's camera {name!r} is not in the model")
            ids.append(int(cam))
        return {
            "view_cameras": ids,
            "view_slots": list(self.slots),
            "view_kinds": [ord(k) for k in self.kinds],
        }


def parse_view(declaration: Any, dim: int) -> StateView:
    """A task's :attr:`~ec2c_gym.tasks.base.Task.state_kinds`: space-separated runs
    ``camera:letters`` (``"wrist:pppqqqqpppz"``), one :data:`KINDS` letter per entry, in
    order, covering the ``dim`` entries; a kind of several entries as whole groups within one
    run. TypeError or ValueError naming what is wrong."""
    if not isinstance(declaration, str):
        raise TypeError(f"state_kinds must be a string, got {type(declaration).__name__}")
    cameras: list[str] = []
    kinds, slots = [], []
    for run in declaration.split():
        camera, sep, letters = run.partition(":")
        if not sep or not camera or not letters:
            raise ValueError(f"state_kinds: {run!r} is not camera:letters")
        camera_model(camera)
        if camera not in cameras:
            cameras.append(camera)
        at = 0
        while at < len(letters):
            k = letters[at]
            if k not in KINDS:
                raise ValueError(f"state_kinds: {k!r} in {run!r} is not one of {''.join(KINDS)}")
            size = KINDS[k][0]
            if letters[at : at + size] != k * size:
                raise ValueError(f"state_kinds: {run!r} at {at}: {k!r} comes in groups of {size}")
            at += size
        kinds.append(letters)
        slots += [cameras.index(camera)] * len(letters)
    if len(slots) != dim:
        raise ValueError(f"state_kinds declares {len(slots)} entries, the task state has {dim}")
    letters = "".join(kinds)
    if "h" in letters and set(letters[letters.index("h") :]) != {"h"}:
        raise ValueError("state_kinds: the hand groups (h) come after the task's own entries")
    return StateView(tuple(cameras), "".join(kinds), tuple(slots))


def draw(view: StateView, ticks: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """An episode's jitter table (ticks, entries) and calibration errors (cameras, 6), drawn in
    this order from ``rng``: the jitter first, as the per-entry model drew it, then 6 values per
    camera in slot order."""
    jitter = rng.standard_normal((ticks, len(view.kinds))) * view.jitter_std
    calibration = rng.standard_normal((len(view.cameras), CALIBRATION_DIM))
    return jitter, calibration * view.calibration_std
