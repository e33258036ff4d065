"""The vector env's observation cameras: each environment's images as its single env renders them.

:class:`RowCameras` holds the current frames of every environment, ``frames[camera]`` of shape
``(N, H, W, 3)`` (uint8), and renders the environments a step asks for. The batch binds the
fields MuJoCo's scene update reads (:data:`RENDER_FIELDS`: the poses of bodies, geoms, sites,
cameras and lights and what the camera remount's ``mj_camlight`` reads); to render environment
``i`` they are copied into one scratch ``MjData`` of the model, and the single env's own
renderer draws it (:meth:`~ec2c_gym.envs.base.EC2CEnv.camera_images`, with the environment's
task record for the task's looks and its episode's camera remount). So an environment's images
equal, bit for bit, those of a single env made with the same keywords, reset with its seed and
given its actions (tested). As in a single env, an environment renders at its reset and then at
every tick that is a multiple of ``camera_every`` since it, and holds its frames in between.

MuJoCo's renderer draws one ``MjData`` a call: this is a loop over the environments that render
on a step; the physics, the stack and the task hooks stay batched.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

#: The ``MjData`` fields a camera image is drawn from (``mjv_updateScene`` and ``mj_camlight``).
RENDER_FIELDS = (
    "qpos",
    "mocap_pos",
    "mocap_quat",
    "xpos",
    "xmat",
    "xquat",
    "geom_xpos",
    "geom_xmat",
    "site_xpos",
    "site_xmat",
    "cam_xpos",
    "cam_xmat",
    "light_xpos",
    "light_xdir",
    "subtree_com",
)


class RowCameras:
    """The observation cameras of a vector env's ``n`` environments (see the module docstring).

    Args:
        env: the vector env's single env (its model is the batch's, its cameras and image size
            the observation's).
        batch: the ``mujoco.batch.Batch`` the environments run on.
        n: the number of environments.
    """

    def __init__(self, env: Any, batch: Any, n: int) -> None:
        cfg = env.obs_config
        self.env, self.every = env, int(cfg.camera_every)
        self.arrays = {name: batch.bind(name) for name in RENDER_FIELDS}
        self.data = mujoco.MjData(env.model)
        h, w = cfg.image_size
        self.frames = {c: np.zeros((n, h, w, 3), np.uint8) for c in cfg.cameras}
        self.remounts: list[np.ndarray | None] = [None] * n

    def reset_row(self, i: int, images: dict[str, np.ndarray], remount: np.ndarray | None) -> None:
        """Environment ``i`` was reset: its reset images and its episode's camera remount."""
        for camera, frames in self.frames.items():
            frames[i] = images[camera]
        self.remounts[i] = None if remount is None else remount.copy()

    def due(self, stepped: np.ndarray, ticks: np.ndarray) -> np.ndarray:
        """The environments that render on this step: those that stepped, at a tick that is a
        multiple of ``camera_every``."""
        return np.flatnonzero(stepped & (ticks % self.every == 0))

    def render(self, rows: np.ndarray, records: list[Any]) -> None:
        """Render environments ``rows`` from the batch's current fields (``records[i]``: their
        task records)."""
        data = self.data
        for i in rows.tolist():
            for name, values in self.arrays.items():
                getattr(data, name)[...] = values[i]
            images = self.env.camera_images(data, records[i], self.remounts[i])
            for camera, frames in self.frames.items():
                frames[i] = images[camera]

    def observation(self) -> dict[str, np.ndarray]:
        """Every environment's current frames (copies)."""
        return {camera: frames.copy() for camera, frames in self.frames.items()}


__all__ = ["RENDER_FIELDS", "RowCameras"]
