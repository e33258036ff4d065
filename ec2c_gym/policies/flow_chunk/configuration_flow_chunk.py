"""Configuration of :class:`~ec2c_gym.policies.flow_chunk.modeling_flow_chunk.FlowChunkPolicy`.

Registered with LeRobot as policy type ``"flow_chunk"``. The defaults are sized for one CPU core
(``benchmarks/bench_policy.py`` measures them): a residual MLP of 3 blocks of width 512 as the
velocity field over the whole flattened chunk, 10 Euler steps at inference, pi0's Beta(1.5, 1)
distribution of the noise fraction, AdamW 1e-3 with a cosine decay, MEAN_STD normalisation (as
``chunk_mlp``).
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from ec2c_gym.policies.vector_input import VectorChunkConfig


@PreTrainedConfig.register_subclass("flow_chunk")
@dataclass
class FlowChunkConfig(VectorChunkConfig):
    """A flow-matching action-chunk policy: a velocity field, conditioned on the observation,
    carries Gaussian noise to a chunk of commands in a few ODE steps, so that a multimodal
    chunk distribution is sampled rather than averaged (the MLP regressor's failure). The
    chunk, the normalisation and the optimizer are
    :class:`~ec2c_gym.policies.vector_input.VectorChunkConfig`'s; with ``inpaint_k_max > 0``
    the committed rows of the flow's state are also held, at inference, on the straight path
    from their noise to the prefix (replacement inpainting).

    Args:
        hidden_dim: Width of the residual blocks.
        n_blocks: Residual blocks (LayerNorm, Linear, GELU, Linear; the observation and the
            time embedding enter every block).
        time_embed_dim: Sinusoidal embedding of the flow time t in [0, 1].
        num_inference_steps: Euler steps from t = 0 (noise) to t = 1 (the chunk).
        time_beta: (a, b) of the Beta distribution training draws the noise fraction 1 - t
            from; pi0's (1.5, 1) weights the noisier times, where the chunk's mode is chosen.
    """

    hidden_dim: int = 512
    n_blocks: int = 3
    time_embed_dim: int = 64
    num_inference_steps: int = 10
    time_beta: tuple[float, float] = (1.5, 1.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("hidden_dim", "n_blocks", "num_inference_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.time_embed_dim < 2 or self.time_embed_dim % 2:
            raise ValueError(f"time_embed_dim must be even and >= 2, got {self.time_embed_dim}")
        if len(self.time_beta) != 2 or min(self.time_beta) <= 0:
            raise ValueError(f"time_beta must be two positive numbers, got {self.time_beta}")
