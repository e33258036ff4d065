"""The committed command prefix of latency-adaptive inpainting (paper, appendix B).

During an inference of latency ``d`` control ticks the robot keeps executing the previous chunk,
so the first ``n = ceil(d / interp)`` model steps of the next chunk are already committed. The
chunk executor (``rust/chunking.rs``) hands the policy that prefix on the new chunk's model-step
grid: ``prefix`` ``(H, D)``, rows ``j < n`` the committed commands, rows ``j >= n`` repeating row
``n - 1`` (the current command when ``n = 0``), and ``mask`` ``(H,)``, 1 on the committed rows.

A policy trained with inpainting sees the same two inputs under the keys :data:`PREFIX_KEY`
(normalised with the action statistics, so it is declared as an input feature) and
:data:`MASK_KEY` (not normalised). Training draws ``n`` uniformly from ``0 .. k_max`` per sample
and builds the prefix from the demonstration's own targets with :func:`training_prefix`, the
same rule the executor applies, so the train-time and deploy-time inputs agree. At deployment the
generated prefix is discarded (the executor replaces those rows by the committed ones).
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: The batch key of the committed prefix ``(B, H, D)`` and of its validity mask ``(B, H)``.
PREFIX_KEY = "observation.command_prefix"
MASK_KEY = "observation.command_prefix_mask"


def padded_prefix(values: Any, previous: Any, n_committed: Any) -> tuple[Any, Any]:
    """The prefix and mask of ``n_committed`` (B,) rows of ``values`` (B, H, D).

    Rows ``j < n`` are ``values[:, j]``; the rest repeat row ``n - 1``, or ``previous`` (B, D)
    (the current command) when ``n = 0``.
    """
    import torch

    b, h, _ = values.shape
    j = torch.arange(h, device=values.device)
    n = torch.as_tensor(n_committed, device=values.device).reshape(b, 1)
    mask = j[None, :] < n
    full = torch.cat([previous[:, None, :], values], dim=1)  # row 0: the current command
    src = torch.minimum(j[None, :] + 1, n)  # committed row j -> j + 1; later rows -> n
    prefix = torch.gather(full, 1, src[..., None].expand(b, h, full.shape[-1]))
    return prefix, mask.to(values.dtype)


def training_prefix(
    action: Any, previous: Any, k_max: int, generator: Any = None
) -> tuple[Any, Any]:
    """A committed prefix per sample, ``n ~ U{0 .. k_max}`` rows of the target chunk."""
    import torch

    b, h, _ = action.shape
    n = torch.randint(0, min(k_max, h) + 1, (b,), generator=generator)
    return padded_prefix(action, previous, n.to(action.device))


def pad_to_horizon(prefix: Any, mask: Any, horizon: int) -> tuple[Any, Any]:
    """An executor prefix ``(H_exec, D)`` / ``(H_exec,)`` extended to the model's ``horizon``
    (a U-Net needs a multiple of 2^levels): later rows repeat the last one, mask 0."""
    extra = horizon - len(prefix)
    if extra < 0:
        raise ValueError(f"the prefix has {len(prefix)} rows, more than the model's {horizon}")
    prefix = np.concatenate([prefix, np.repeat(prefix[-1:], extra, axis=0)])
    return prefix, np.concatenate([mask, np.zeros(extra, dtype=mask.dtype)])


__all__ = ["MASK_KEY", "PREFIX_KEY", "pad_to_horizon", "padded_prefix", "training_prefix"]
