"""Diffusion Policy with latency-adaptive inpainting (paper, appendix B), on LeRobot's DP.

:class:`InpaintDiffusionPolicy` is LeRobot's Diffusion Policy whose noise-prediction network,
:class:`PrefixConditionedUnet1d`, is LeRobot's 1-D temporal U-Net with its first block widened:
it receives, concatenated channel-wise with the noisy action chunk ``(B, H, D)``, the committed
command prefix ``(B, H, D)`` and its validity mask ``(B, H, 1)`` (:mod:`ec2c_gym.policies.prefix`).
Training (:class:`InpaintDiffusionModel`) draws the number of committed steps per sample from
``0 .. inpaint_k_max`` and builds the prefix from the demonstration's own commands; the loss and
the DDIM sampler are LeRobot's. With ``inpaint_k_max = 0`` it is plain Diffusion Policy. The
global conditioning is the state history ``(B, T_obs, d)`` flattened plus the task state and
camera features of the current frame only (LeRobot's encoder or, ``image_encoder="conv"``, the
CPU one of :mod:`ec2c_gym.policies.vision`); the action window starts at the current step, and
:meth:`InpaintDiffusionPolicy.predict_action_chunk` returns the whole horizon from the batch it
is given. How and why it departs from LeRobot's ``DiffusionPolicy``: ``docs/policies.md``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager

import einops
import torch
from lerobot.policies.diffusion.modeling_diffusion import (
    DiffusionConditionalResidualBlock1d,
    DiffusionConditionalUnet1d,
    DiffusionModel,
)
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor

from ec2c_gym.policies.inpaint_diffusion.configuration_inpaint_diffusion import (
    InpaintDiffusionConfig,
)
from ec2c_gym.policies.prefix import MASK_KEY, PREFIX_KEY
from ec2c_gym.policies.queue import ChunkQueue
from ec2c_gym.policies.vision import CameraEncoder

STATE, ENV_STATE = "observation.state", "observation.environment_state"
IMAGES = "observation.images"


class PrefixConditionedUnet1d(DiffusionConditionalUnet1d):
    """LeRobot's U-Net whose input is ``[noisy chunk, prefix, mask]`` (``2 D + 1`` channels).

    The prefix is attached for the duration of a :meth:`conditioned_on` block, so LeRobot's loss
    and sampler call the network exactly as they call the stock one.
    """

    def __init__(self, config: InpaintDiffusionConfig, global_cond_dim: int) -> None:
        super().__init__(config, global_cond_dim)
        self.inpaint = config.inpaint_k_max > 0
        self._condition: Tensor | None = None
        if self.inpaint:
            d = config.action_feature.shape[0]
            self.down_modules[0][0] = DiffusionConditionalResidualBlock1d(
                2 * d + 1,
                config.down_dims[0],
                cond_dim=config.diffusion_step_embed_dim + global_cond_dim,
                kernel_size=config.kernel_size,
                n_groups=config.n_groups,
                use_film_scale_modulation=config.use_film_scale_modulation,
            )

    @contextmanager
    def conditioned_on(self, prefix: Tensor | None, mask: Tensor | None) -> Iterator[None]:
        """Within the block, every forward pass sees ``prefix`` (B, H, D) and ``mask`` (B, H)."""
        if self.inpaint:
            if prefix is None or mask is None:
                raise ValueError(f"an inpainting policy needs {PREFIX_KEY} and {MASK_KEY}")
            self._condition = torch.cat([prefix, mask[..., None].to(prefix.dtype)], dim=-1)
        try:
            yield
        finally:
            self._condition = None

    def forward(self, x: Tensor, timestep: Tensor | int, global_cond=None) -> Tensor:
        if self.inpaint:
            if self._condition is None:
                raise RuntimeError("PrefixConditionedUnet1d called outside conditioned_on()")
            x = torch.cat([x, self._condition.expand(x.shape[0], -1, -1)], dim=-1)
        return super().forward(x, timestep, global_cond=global_cond)


class InpaintDiffusionModel(DiffusionModel):
    """LeRobot's ``DiffusionModel`` with the prefix-conditioned U-Net and current-frame inputs."""

    def __init__(self, config: InpaintDiffusionConfig) -> None:
        super().__init__(config)
        if config.image_features and config.image_encoder == "conv":
            # One encoder shared by the cameras, as LeRobot's; every camera has one shape.
            shape = next(iter(config.image_features.values())).shape
            k = config.spatial_softmax_num_keypoints
            self.rgb_encoder = CameraEncoder(shape, "conv", k, config.crop_ratio)
        cond = config.robot_state_feature.shape[0] * config.n_obs_steps
        if config.env_state_feature is not None:
            cond += config.env_state_feature.shape[0]
        if config.image_features:
            cond += self.rgb_encoder.feature_dim * len(config.image_features)
        self.unet = PrefixConditionedUnet1d(config, global_cond_dim=cond)

    def _prepare_global_conditioning(self, batch: dict[str, Tensor]) -> Tensor:
        feats = [batch[STATE].flatten(start_dim=1)]
        if self.config.image_features:
            images = batch[IMAGES]  # (B, n_cameras, C, H, W): the current frame
            encoded = self.rgb_encoder(einops.rearrange(images, "b n ... -> (b n) ..."))
            feats.append(einops.rearrange(encoded, "(b n) f -> b (n f)", b=images.shape[0]))
        if self.config.env_state_feature is not None:
            env_state = batch[ENV_STATE]
            # A windowed task state (lerobot-train windows every observation key): its current
            # frame, the only one the model conditions on.
            feats.append(env_state[:, -1] if env_state.ndim == 3 else env_state)
        return torch.cat(feats, dim=-1)

    def compute_loss(self, batch: dict[str, Tensor]) -> Tensor:
        with self.unet.conditioned_on(batch.get(PREFIX_KEY), batch.get(MASK_KEY)):
            return super().compute_loss(batch)

    def generate_actions(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """The whole chunk ``(B, horizon, D)`` (normalised)."""
        global_cond = self._prepare_global_conditioning(batch)
        with self.unet.conditioned_on(batch.get(PREFIX_KEY), batch.get(MASK_KEY)):
            return self.conditional_sample(batch[STATE].shape[0], global_cond, noise=noise)


class InpaintDiffusionPolicy(ChunkQueue, PreTrainedPolicy):
    """Diffusion Policy with latency-adaptive inpainting; see the module docstring."""

    config_class = InpaintDiffusionConfig
    name = "inpaint_diffusion"

    def __init__(self, config: InpaintDiffusionConfig, **kwargs) -> None:
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.diffusion = InpaintDiffusionModel(config)
        self._queue: deque[Tensor] = deque(maxlen=config.n_action_steps)

    def get_optim_params(self) -> dict:
        return self.diffusion.parameters()

    def _inputs(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The state as (B, T_obs, d) and the cameras stacked, as LeRobot's model expects."""
        batch = dict(batch)
        state = batch[STATE]
        if state.ndim == 2:
            batch[STATE] = state.reshape(state.shape[0], self.config.n_obs_steps, -1)
        if self.config.image_features:
            batch[IMAGES] = torch.stack([batch[k] for k in self.config.image_features], dim=1)
        return batch

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        loss = self.diffusion.compute_loss(self._inputs(batch))
        return loss, {"mse": loss.item()}

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        self.eval()
        return self.diffusion.generate_actions(self._inputs(batch), noise=noise)
