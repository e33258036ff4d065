"""MuJoCo's passive viewer on an env, paced to real time: ``render_mode="human"`` and teleop's.

:class:`LiveView` opens ``mujoco.viewer.launch_passive`` on an env's model and data (no UI
panels; the camera behind and above the base) and :meth:`LiveView.draw` shows one control tick
with an overlay, then sleeps to the tick's real time: one 60 Hz tick per 1/60 s, dropping frames
(never more than :data:`MAX_FRAME_GAP_S` apart) rather than fall behind. :func:`overlay` is
the env's text: the time, the stages reached, C - E (mm) and the TCP force (N) of each arm.
A viewer needs a display: :func:`check_display` raises ``ValueError`` where there is none
(Linux without ``DISPLAY``: run under ``xvfb-run``, or render ``rgb_array``).
"""

from __future__ import annotations

import os
import sys
import time
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from ec2c_gym.robot.constants import WRENCH_DIM

if TYPE_CHECKING:
    import mujoco

#: The longest the viewer goes without drawing while it drops frames to keep real time (s).
MAX_FRAME_GAP_S = 1.0 / 30.0


def check_display() -> None:
    """``ValueError`` where MuJoCo's viewer cannot open a window (Linux without a display)."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise ValueError(
            "render_mode='human' needs a display (DISPLAY is not set): run under xvfb-run, "
            "or render 'rgb_array'"
        )


def overlay(time_s: float, info: dict[str, Any], n_arms: int) -> tuple[list[str], list[str]]:
    """The overlay's labels and values: the time, the stages reached, and per arm C - E (mm)
    and the TCP force (N)."""
    reached = [k for k, v in info["stages"].items() if v]
    labels, values = ["time", "stages"], [f"{time_s:.1f} s", ", ".join(reached) or "-"]
    for a in range(n_arms):
        arm = f" ({a})" if n_arms > 1 else ""
        mismatch = np.asarray(info["mismatch"])[7 * a : 7 * a + 3] * 1000
        force = np.asarray(info["tcp_wrench"])[WRENCH_DIM * a : WRENCH_DIM * a + 3]
        labels += [f"C - E (mm){arm}", f"force (N){arm}"]
        values += [" ".join(f"{v:+.1f}" for v in mismatch), " ".join(f"{v:+.1f}" for v in force)]
    return labels, values


class LiveView:
    """The passive viewer on ``model`` and ``data``, paced to ``control_dt`` (s) a tick."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, control_dt: float) -> None:
        import mujoco.viewer

        self.control_dt = control_dt
        self.handle = mujoco.viewer.launch_passive(
            model, data, show_left_ui=False, show_right_ui=False
        )
        with self.handle.lock():  # a view of the workspace from behind and above the base
            cam = self.handle.cam
            cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = (0.3, 0, 0.1), 1.3, 180, -30
        self._next = time.perf_counter()
        #: Seconds between a tick's start and its drawing, and the frame times (for the docs).
        self.lags: list[float] = []
        self.frames: list[float] = []

    @property
    def running(self) -> bool:
        """Whether the window is open (a person may close it)."""
        return bool(self.handle.is_running())

    def draw(self, labels: list[str], values: list[str]) -> None:
        """One tick: drawn when it leaves time for it (and at least every MAX_FRAME_GAP_S),
        then a sleep to the tick's real time."""
        self._next += self.control_dt
        start = time.perf_counter()
        # The physics keeps real time; a slow renderer drops frames rather than slowing it.
        if not self.frames or start < self._next or start - self.frames[-1] > MAX_FRAME_GAP_S:
            scale, corner = mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT
            self.handle.set_texts([(scale, corner, "\n".join(labels), "\n".join(values))])
            self.handle.sync()
            now = time.perf_counter()
            self.lags.append(now - start)
            self.frames.append(now)
        pause = self._next - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        elif pause < -MAX_FRAME_GAP_S:
            self._next = time.perf_counter()  # far behind (a stall): do not race to catch up

    def hold(self, labels: list[str], values: list[str]) -> None:
        """Draw the scene without a tick (a session waiting), for one tick's time."""
        scale, corner = mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT
        self.handle.set_texts([(scale, corner, "\n".join(labels), "\n".join(values))])
        self.handle.sync()
        time.sleep(self.control_dt)
        self._next = time.perf_counter()

    def close(self) -> None:
        """Close the window and wait for the viewer's thread to let its GL context go (a
        process that exits while it still holds it crashes in the GL driver's teardown)."""
        self.handle.close()
        deadline = time.perf_counter() + 5.0
        while self.handle.is_running() and time.perf_counter() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)


__all__ = ["MAX_FRAME_GAP_S", "LiveView", "check_display", "overlay"]
