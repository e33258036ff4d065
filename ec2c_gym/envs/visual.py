"""Visual conditions: the same dynamics seen differently (the paper's A1 and A2, Table 5).

``visual_condition="A1"`` is the scene as modelled (every env's default). ``"A2"`` is another
room: the key light moved to the operator's left, warmer and brighter, the headlight dimmed,
another tabletop (a blue-grey tint over the table's checker at a coarser repeat), and each
episode the observation cameras remounted, moved by up to 5 mm and turned by up to 2 degrees
(uniform, per axis, while the camera renders). Nothing that the physics, the task state or the
operators read changes: only what a camera shows. The remount is drawn after every other draw
of the reset and only under A2, so a seed's scene, noise and hidden parameters are the same
under both.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np

from ec2c_gym.robot.config import VISUAL_CONDITIONS


@dataclass(frozen=True)
class Look:
    """One condition's appearance: the key light (position m, direction, diffuse RGB), the
    headlight (diffuse and ambient RGB), the table material's RGBA tint and texture repeat, and
    the cameras' remount ranges (m and rad, uniform +- per axis)."""

    light_pos: tuple[float, float, float]
    light_dir: tuple[float, float, float]
    light_diffuse: tuple[float, float, float]
    headlight_diffuse: tuple[float, float, float]
    headlight_ambient: tuple[float, float, float]
    table_rgba: tuple[float, float, float, float]
    table_texrepeat: tuple[float, float]
    camera_shift_m: float
    camera_turn_rad: float


#: A1 repeats the MJCF's own values (``arx_r5/table.xml``), so applying it changes nothing.
LOOKS = {
    "A1": Look(
        (0.3, -0.5, 1.2), (0.0, 0.4, -1.0), (0.5, 0.5, 0.5), (0.6, 0.6, 0.6), (0.3, 0.3, 0.3),
        (1.0, 1.0, 1.0, 1.0), (8.0, 8.0), 0.0, 0.0,
    ),
    "A2": Look(
        (-0.2, 0.6, 1.0), (0.3, -0.5, -1.0), (0.8, 0.7, 0.5), (0.35, 0.35, 0.35),
        (0.2, 0.2, 0.25), (0.55, 0.65, 0.9, 1.0), (3.0, 3.0), 0.005, np.deg2rad(2.0),
    ),
}  # fmt: skip


class VisualScene:
    """A compiled model's look under ``condition`` (one of ``VISUAL_CONDITIONS``, checked by
    ``ObservationConfig``) and its observation cameras' remounts."""

    def __init__(self, model: mujoco.MjModel, condition: str, cameras: tuple[str, ...]) -> None:
        self.condition = condition
        self.look = look = LOOKS[condition]
        self._cams = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, c) for c in cameras], dtype=int
        )
        self._pos = model.cam_pos[self._cams].copy()
        self._quat = model.cam_quat[self._cams].copy()
        light = model.light("key").id
        model.light_pos[light] = look.light_pos
        model.light_dir[light] = np.asarray(look.light_dir) / np.linalg.norm(look.light_dir)
        model.light_diffuse[light] = look.light_diffuse
        model.vis.headlight.diffuse = look.headlight_diffuse
        model.vis.headlight.ambient = look.headlight_ambient
        table = model.material("table").id
        model.mat_rgba[table] = look.table_rgba
        model.mat_texrepeat[table] = look.table_texrepeat

    def draw(self, rng: np.random.Generator) -> np.ndarray | None:
        """An episode's remount, ``(cameras, 6)``: shift (m) and rotation vector (rad); None
        (and nothing drawn) when the condition has none."""
        look = self.look
        if look.camera_shift_m == 0.0 and look.camera_turn_rad == 0.0:
            return None
        scale = np.r_[np.full(3, look.camera_shift_m), np.full(3, look.camera_turn_rad)]
        return rng.uniform(-1.0, 1.0, (len(self._cams), 6)) * scale

    @contextmanager
    def remounted(
        self, model: mujoco.MjModel, data: mujoco.MjData, remount: np.ndarray | None
    ) -> Iterator[None]:
        """Within the block the observation cameras stand remounted (``cam_xpos``/``cam_xmat``
        recomputed); after it, where they were: the perception model reads the cameras' poses,
        and a remount must not change the task state."""
        if remount is None:
            yield
            return
        for row, cam in enumerate(self._cams):
            quat = self._quat[row].copy()
            mujoco.mju_quatIntegrate(quat, remount[row, 3:], 1.0)  # turned in the camera's frame
            model.cam_pos[cam] = self._pos[row] + remount[row, :3]
            model.cam_quat[cam] = quat
        mujoco.mj_camlight(model, data)
        try:
            yield
        finally:
            model.cam_pos[self._cams] = self._pos
            model.cam_quat[self._cams] = self._quat
            mujoco.mj_camlight(model, data)


__all__ = ["LOOKS", "VISUAL_CONDITIONS", "Look", "VisualScene"]
