"""The chunk queue of LeRobot's ``select_action`` for every policy here: one chunk predicted
when the queue is empty, its first ``n_action_steps`` rows executed one a call.

:class:`ChunkQueue` goes before ``PreTrainedPolicy`` in a policy's bases; the policy makes
``self._queue`` (a ``deque`` of ``maxlen=config.n_action_steps``) in its ``__init__`` and has a
``predict_action_chunk(batch, noise=...)`` (noise for the samplers, ignored by a regressor).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any


class ChunkQueue:
    """``select_action`` and ``reset`` over a queue of chunk rows (see the module docstring)."""

    _queue: deque[Any]
    config: Any
    predict_action_chunk: Callable[..., Any]

    def reset(self) -> None:
        self._queue.clear()

    def select_action(self, batch: dict[str, Any], noise: Any = None) -> Any:
        import torch

        if not self._queue:
            with torch.no_grad():
                chunk = self.predict_action_chunk(batch, noise=noise)
            self._queue.extend(chunk[:, : self.config.n_action_steps].transpose(0, 1))
        return self._queue.popleft()


__all__ = ["ChunkQueue"]
