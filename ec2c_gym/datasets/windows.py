"""History and target windows of a recorded dataset by index arithmetic.

:class:`EpisodeWindows` loads the columns a view needs once, as tensors, and gathers whole
batches of windows with one indexing operation per key, with LeRobot's semantics:

* a window of frame ``i`` at frame offsets ``o_1 .. o_K`` reads frames ``i + o_k`` of ``i``'s
  episode; an offset that leaves the episode reads its first or last frame instead and is
  flagged as padding (``<key>_is_pad``), exactly as LeRobot's ``delta_timestamps`` do;
* offsets are whole frames (LeRobot rounds seconds to frames at the dataset's fps).

Items are numbered as the wrapped ``LeRobotDataset``'s are (the frames of the selected
episodes, in order), so ``windows.gather(key, items, offsets)`` equals stacking LeRobot's
items; ``tests/test_policies_data.py`` checks it.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class EpisodeWindows:
    """Columns of one ``LeRobotDataset`` (its selected episodes), windowed by index arithmetic.

    Args:
        dataset: a ``LeRobotDataset`` (any ``episodes`` selection).
        keys: the columns to load (fixed-size vectors, e.g. ``"observation.state"``).
    """

    def __init__(self, dataset: Any, keys: tuple[str, ...]) -> None:
        import torch

        table = dataset.hf_dataset.data
        global_index = table.column("index").to_numpy()
        episode = table.column("episode_index").to_numpy()
        eps = dataset.meta.episodes
        lo = {
            int(e): int(f)
            for e, f in zip(eps["episode_index"], eps["dataset_from_index"], strict=True)
        }
        hi = {
            int(e): int(t)
            for e, t in zip(eps["episode_index"], eps["dataset_to_index"], strict=True)
        }
        n = len(global_index)
        # Rows of one episode are contiguous in the selection: its first row is where it starts.
        first_row = np.zeros(n, dtype=np.int64)
        starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])
        for s, e in zip(starts, np.r_[starts[1:], n], strict=True):
            first_row[s:e] = s
        self._torch = torch
        self.n = n
        self.episode = torch.from_numpy(episode.astype(np.int64))
        self._pos = torch.from_numpy(
            global_index - np.array([lo[int(e)] for e in episode], dtype=np.int64)
        )  # frame within its episode
        self._len = torch.from_numpy(
            np.array([hi[int(e)] - lo[int(e)] for e in episode], dtype=np.int64)
        )
        self._first = torch.from_numpy(first_row)
        self.columns: dict[str, Any] = {}
        for key in keys:
            col = table.column(key).combine_chunks()
            values = col.flatten().to_numpy().reshape(len(col), -1)
            self.columns[key] = torch.from_numpy(
                np.array(values, dtype=np.float32)
            )  # a writable copy

    def __len__(self) -> int:
        return self.n

    @property
    def position(self) -> Any:
        """Each item's frame within its episode (``int64`` tensor)."""
        return self._pos

    def gather(self, key: str, items: Any, offsets: Any) -> tuple[Any, Any]:
        """Windows of ``key`` at ``offsets`` (K frames) around ``items`` (B item numbers).

        Returns ``(values (B, K, d) float32, is_pad (B, K) bool)``.
        """
        torch = self._torch
        items = torch.as_tensor(items, dtype=torch.int64)
        offsets = torch.as_tensor(offsets, dtype=torch.int64)
        want = self._pos[items, None] + offsets[None, :]
        last = self._len[items, None] - 1
        is_pad = (want < 0) | (want > last)
        rows = self._first[items, None] + torch.minimum(want.clamp(min=0), last)
        return self.columns[key][rows], is_pad


__all__ = ["EpisodeWindows"]
