"""LeRobot's AdamW preset, stepped by torch's fused kernel.

LeRobot's ``AdamWConfig`` builds ``torch.optim.AdamW`` with torch's default implementation,
which on the CPU updates the parameters one tensor at a time in Python; torch's fused kernel
runs the same update (the same betas, eps, weight decay and learning rate) in one call per
step: 3.1x faster for the flow policy's 3.4 M parameters on one CPU thread, 8-33 % faster on a
whole training step (``benchmarks/bench_optimizer.py``, docs/benchmarks.md).
:class:`FusedAdamWConfig` is that preset with ``fused`` chosen by the parameters' device: the
fused kernel where torch has one for it (CPU, CUDA, MPS), torch's default elsewhere. The two
agree to float32 rounding, not bit for bit (tested). It is registered in LeRobot's optimizer
registry as ``"adamw_fused"``, so a ``lerobot-train`` configuration that names it decodes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import torch
from lerobot.optim.optimizers import AdamWConfig, OptimizerConfig

#: The device types with torch's fused AdamW kernel (torch 2.4 and later).
FUSED_DEVICES = frozenset({"cpu", "cuda", "mps", "xpu"})


def _tensors(params: list[Any]) -> list[torch.Tensor]:
    """The tensors of ``params``: tensors, or LeRobot's parameter groups (dicts)."""
    out: list[torch.Tensor] = []
    for item in params:
        out += item["params"] if isinstance(item, dict) else [item]
    return out


def fused_supported(params: list[Any]) -> bool:
    """Whether torch's fused AdamW kernel runs on every parameter's device and dtype."""
    tensors = _tensors(params)
    return bool(tensors) and all(
        t.device.type in FUSED_DEVICES and t.is_floating_point() for t in tensors
    )


@OptimizerConfig.register_subclass("adamw_fused")
@dataclass
class FusedAdamWConfig(AdamWConfig):
    """:class:`lerobot.optim.optimizers.AdamWConfig`, fused where torch supports the device."""

    def build(self, params: Any) -> torch.optim.Optimizer:
        # A policy hands a generator of its parameters, or groups that may hold one.
        params = [dict(g, params=list(g["params"])) if isinstance(g, dict) else g for g in params]
        kwargs = asdict(self)
        kwargs.pop("grad_clip_norm")
        return torch.optim.AdamW(params, **kwargs, fused=fused_supported(params) or None)
