"""A view's camera frames decoded once, so that training never decodes video in its loop.

:class:`FrameCache` decodes, for every selected episode and camera, the frames the cameras
rendered (every ``camera_every``-th frame: a recording's cameras run at ``camera_fps`` and hold
their frame in between, the episode metadata says how often) through LeRobot's own decoder,
and keeps them as one ``uint8`` tensor ``(N, C, H, W)`` a camera. Frame ``t`` of an episode
reads the rendered frame ``t // camera_every``, which is what the held frame at ``t`` was before
the video's compression. A batch is one indexing operation a camera; the pixel values are
LeRobot's decoded values rounded to ``uint8`` (the loss there is below 1/510).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ec2c_gym.robot.config import camera_feature


class FrameCache:
    """The rendered frames of ``cameras`` in ``dataset``'s selected episodes.

    Args:
        dataset: a ``LeRobotDataset`` (any ``episodes`` selection, items in its order).
        episode: per item, its episode index; ``position``: per item, its frame in the episode.
        cameras: camera names (their features: :func:`~ec2c_gym.robot.config.camera_feature`).
        camera_every: per episode index, control ticks between rendered frames (1 if absent).
        progress: a ``tqdm``-like callable wrapping the episodes (None: quiet).
    """

    def __init__(
        self,
        dataset: Any,
        episode: np.ndarray,
        position: np.ndarray,
        cameras: tuple[str, ...],
        camera_every: dict[int, int],
        progress: Any = None,
    ) -> None:
        import torch
        from lerobot.datasets.video_utils import decode_video_frames

        meta = dataset.meta
        fps = meta.fps
        episodes = list(dict.fromkeys(int(e) for e in episode))
        lengths = {
            int(e): int(t) - int(f)
            for e, f, t in zip(
                meta.episodes["episode_index"],
                meta.episodes["dataset_from_index"],
                meta.episodes["dataset_to_index"],
                strict=True,
            )
        }
        every = {e: int(camera_every.get(e, 1)) for e in episodes}
        first, n = {}, 0
        for e in episodes:
            first[e] = n
            n += -(-lengths[e] // every[e])
        self.frames: dict[str, Any] = {}
        for cam in cameras:
            key = camera_feature(cam)
            h, w, c = meta.features[key]["shape"]
            out = torch.empty((n, c, h, w), dtype=torch.uint8)
            for e in progress(episodes) if progress is not None else episodes:
                ep = meta.episodes[e]
                start = ep[f"videos/{key}/from_timestamp"]
                ticks = range(0, lengths[e], every[e])
                stamps = [start + t / fps for t in ticks]
                path = dataset.root / meta.get_video_file_path(e, key)
                decoded = decode_video_frames(path, stamps, dataset.tolerance_s, "pyav")
                out[first[e] : first[e] + len(stamps)] = (decoded * 255.0).round().to(torch.uint8)
            self.frames[key] = out
        base = np.array([first[int(e)] for e in episode], dtype=np.int64)
        step = np.array([every[int(e)] for e in episode], dtype=np.int64)
        self._row = torch.from_numpy(base + np.asarray(position, dtype=np.int64) // step)

    def to(self, device: str, fraction: float = 0.5) -> bool:
        """Moves the frames onto ``device`` if they take at most ``fraction`` of its free memory
        (a CUDA device; the CPU holds them already); returns whether they are there."""
        import torch

        if device != "cuda":
            return device == "cpu"
        size = sum(f.numel() for f in self.frames.values())
        if size > fraction * torch.cuda.mem_get_info()[0]:
            return False
        self.frames = {k: f.to(device) for k, f in self.frames.items()}
        self._row = self._row.to(device)
        return True

    def gather(self, key: str, items: Any) -> Any:
        """The frames ``(B, C, H, W)`` (``uint8``, on their device) of ``key`` at ``items``."""
        return self.frames[key][self._row[items.to(self._row.device)]]

    @property
    def nbytes(self) -> int:
        return sum(int(f.numel()) for f in self.frames.values())


__all__ = ["FrameCache"]
