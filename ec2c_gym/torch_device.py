"""Where torch runs: ``--device {auto,cpu,cuda,mps}`` resolved once, before anything is written.

``auto`` is CUDA where torch sees a GPU, else the CPU (never MPS by itself: its kernels differ
enough from the CPU's that a run should ask for it). A device torch cannot use raises
``ValueError`` naming it, so a CLI refuses it in one line with nothing written.
"""

from __future__ import annotations

#: The devices a command accepts.
TORCH_DEVICES = ("auto", "cpu", "cuda", "mps")


def resolve_device(name: str) -> str:
    """``"cpu"``, ``"cuda"`` or ``"mps"`` for ``name`` in :data:`TORCH_DEVICES`; ``ValueError``
    for an unknown name or a device this machine's torch cannot use."""
    import torch

    if name not in TORCH_DEVICES:
        raise ValueError(f"device must be one of {', '.join(TORCH_DEVICES)}, got {name!r}")
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device cuda: torch sees no CUDA GPU on this machine")
    if name == "mps" and not torch.backends.mps.is_available():
        raise ValueError("device mps: torch sees no Apple GPU (MPS) on this machine")
    return name


__all__ = ["TORCH_DEVICES", "resolve_device"]
