"""Episode videos: a wrapper that keeps rendered frames at a fixed rate, and GIF writing."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import imageio.v3 as iio
import numpy as np


class FrameRecorder(gym.Wrapper):
    """Keeps ``env.render()`` frames at ``fps`` while :attr:`recording` (from the reset on).

    The env must be made with ``render_mode="rgb_array"``. :meth:`take` returns the frames kept
    since the last reset and stops recording; ``recording = True`` starts it for the next
    episode.
    """

    def __init__(self, env: gym.Env, fps: int = 20) -> None:
        super().__init__(env)
        if env.render_mode != "rgb_array":
            raise ValueError('FrameRecorder needs an env made with render_mode="rgb_array"')
        self.every = max(1, round(1.0 / (fps * env.unwrapped.control_dt)))  # type: ignore[attr-defined]
        self.fps = fps
        self.recording = False
        self._frames: list[np.ndarray] = []
        self._tick = 0

    def reset(self, **kwargs: Any):
        out = self.env.reset(**kwargs)
        self._frames, self._tick = [], 0
        if self.recording:
            self._frames.append(self._frame())
        return out

    def step(self, action: Any):
        out = self.env.step(action)
        self._tick += 1
        if self.recording and self._tick % self.every == 0:
            self._frames.append(self._frame())
        return out

    def _frame(self) -> np.ndarray:
        # render_mode "rgb_array" (checked in __init__): one (H, W, 3) frame.
        return cast(np.ndarray, self.env.render())

    def take(self) -> list[np.ndarray]:
        frames, self._frames, self.recording = self._frames, [], False
        return frames


def write_gif(path: str | Path, frames: list[np.ndarray], fps: int = 20) -> None:
    """Writes ``frames`` as a looping GIF at ``fps``."""
    iio.imwrite(Path(path), np.stack(frames), duration=round(1000 / fps), loop=0)


__all__ = ["FrameRecorder", "write_gif"]
