"""A conditional flow-matching action-chunk policy (pi0's objective), LeRobot-compatible.

The normalised chunk ``a`` (H, D) is reached from Gaussian noise ``e`` along ``x_t = (1 - t) e +
t a``, t in [0, 1]; :class:`VelocityField` learns the path's velocity ``a - e`` from ``x_t``, t
and the observation (``observation.state``, the history flattened into it, and
``observation.environment_state`` when configured, the cameras encoded by
:mod:`ec2c_gym.policies.vision`) by mean-squared error over the rows inside
the episode, the noise fraction ``1 - t`` drawn from a Beta distribution (pi0's (1.5, 1)).
Sampling integrates the field from noise in ``num_inference_steps`` Euler steps: where a
regressor predicts the mean of the chunks a situation was demonstrated with, the flow samples
one of them. With ``inpaint_k_max > 0`` the committed prefix and its mask
(:mod:`ec2c_gym.policies.prefix`) are inputs of the field (0 .. k_max committed rows per
training sample), and at inference the committed rows of ``x_t`` are held on their straight
path from their noise to the prefix (replacement inpainting), so that the rest continues them;
the returned chunk starts with the prefix.
"""

from __future__ import annotations

import math
from collections import deque

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn

from ec2c_gym.policies.flow_chunk.configuration_flow_chunk import FlowChunkConfig
from ec2c_gym.policies.prefix import MASK_KEY, PREFIX_KEY
from ec2c_gym.policies.queue import ChunkQueue
from ec2c_gym.policies.vector_input import input_vector, input_width
from ec2c_gym.policies.vision import ImageFeatures


def time_embedding(t: Tensor, dim: int) -> Tensor:
    """Sinusoidal features (B, dim) of flow times t (B,) in [0, 1], frequencies 1 to 100."""
    freqs = torch.exp(torch.linspace(0.0, math.log(100.0), dim // 2, device=t.device))
    angles = 2 * math.pi * t[:, None] * freqs[None, :]
    return torch.cat([angles.sin(), angles.cos()], dim=-1)


class ResidualBlock(nn.Module):
    """``h + MLP(LayerNorm(h) * (1 + scale) + shift)``, scale and shift from the condition."""

    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(hidden)
        self.film = nn.Linear(hidden, 2 * hidden)
        self.mlp = nn.Sequential(nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, hidden))

    def forward(self, h: Tensor, cond: Tensor) -> Tensor:
        scale, shift = self.film(cond).chunk(2, dim=-1)
        return h + self.mlp(self.norm(h) * (1 + scale) + shift)


class VelocityField(nn.Module):
    """The flow's velocity ``(B, H * D)`` at ``x_t`` (flattened), t and the condition."""

    def __init__(self, chunk_dim: int, cond_dim: int, config: FlowChunkConfig) -> None:
        super().__init__()
        hidden, self.time_dim = config.hidden_dim, config.time_embed_dim
        self.inp = nn.Linear(chunk_dim, hidden)
        self.cond = nn.Sequential(nn.Linear(cond_dim + self.time_dim, hidden), nn.GELU())
        self.blocks = nn.ModuleList(ResidualBlock(hidden) for _ in range(config.n_blocks))
        self.out = nn.Sequential(nn.LayerNorm(hidden), nn.Linear(hidden, chunk_dim))

    def forward(self, x: Tensor, t: Tensor, cond: Tensor) -> Tensor:
        c = self.cond(torch.cat([cond, time_embedding(t, self.time_dim)], dim=-1))
        h = self.inp(x)
        for block in self.blocks:
            h = block(h, c)
        return self.out(h)


class FlowChunkPolicy(ChunkQueue, PreTrainedPolicy):
    """See the module docstring and :class:`FlowChunkConfig`."""

    config_class = FlowChunkConfig
    name = "flow_chunk"

    def __init__(self, config: FlowChunkConfig, **kwargs) -> None:
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.action_dim = config.action_feature.shape[0]
        chunk_dim = config.horizon * self.action_dim
        self.vision = ImageFeatures(config) if config.image_features else None
        self.field = VelocityField(chunk_dim, input_width(config), config)
        a, b = config.time_beta
        self._beta = torch.distributions.Beta(torch.tensor(float(a)), torch.tensor(float(b)))
        self._queue: deque[Tensor] = deque(maxlen=config.n_action_steps)

    def get_optim_params(self) -> dict:
        return self.parameters()

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        action = batch["action"]
        b = action.shape[0]
        noise = torch.randn_like(action)
        t = 1.0 - self._beta.sample((b,)).to(action.device)
        x_t = (1 - t)[:, None, None] * noise + t[:, None, None] * action
        velocity = self.field(
            x_t.flatten(start_dim=1), t, input_vector(self.config, batch, self.vision)
        )
        err = (velocity.reshape(action.shape) - (action - noise)).pow(2).mean(-1)
        valid = (~batch["action_is_pad"]).to(err.dtype)
        loss = (err * valid).sum() / valid.sum().clamp(min=1.0)
        return loss, {"mse": loss.item()}

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """The chunk ``(B, horizon, D)`` (normalised) from ``noise`` (drawn when None)."""
        self.eval()
        cond = input_vector(self.config, batch, self.vision)
        b, shape = cond.shape[0], (cond.shape[0], self.config.horizon, self.action_dim)
        e = torch.randn(shape, device=cond.device) if noise is None else noise.to(cond.device)
        committed = None
        if self.config.inpaint_k_max > 0:
            committed = batch[MASK_KEY][..., None] > 0.5
            prefix = batch[PREFIX_KEY]
        x, n = e.clone(), self.config.num_inference_steps
        for i in range(n):
            t = torch.full((b,), i / n, device=cond.device)
            if committed is not None:
                x = torch.where(committed, (1 - i / n) * e + (i / n) * prefix, x)
            x = x + self.field(x.flatten(start_dim=1), t, cond).reshape(shape) / n
        if committed is not None:
            x = torch.where(committed, prefix, x)
        return x
