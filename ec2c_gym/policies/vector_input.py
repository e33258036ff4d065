"""What the chunk policies that read one input vector share (``chunk_mlp``, ``flow_chunk``).

:class:`VectorChunkConfig` (not a policy type of its own) holds their common settings and
checks: the chunk (``horizon``, ``n_action_steps``), the committed prefix (``inpaint_k_max``),
mean-and-std normalisation, AdamW (fused: :mod:`ec2c_gym.policies.optimizer`) with a warm-up
and cosine decay, STATE, ENV and VISUAL inputs, the action window from the current step, the
camera encoder (:mod:`ec2c_gym.policies.vision`). :func:`input_width` and :func:`input_vector`
are the vector itself: ``observation.state`` (a history flattened into it by the training
view), then ``observation.environment_state`` when configured, then the cameras' features (the
current frame), then with ``inpaint_k_max > 0`` the committed prefix flattened and its mask
(:mod:`ec2c_gym.policies.prefix`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, NormalizationMode
from lerobot.optim.schedulers import DiffuserSchedulerConfig

from ec2c_gym.policies.optimizer import FusedAdamWConfig
from ec2c_gym.policies.prefix import MASK_KEY, PREFIX_KEY
from ec2c_gym.policies.vision import VISION_BACKBONES, image_width

STATE, ENV_STATE = "observation.state", "observation.environment_state"


def _mean_std() -> dict[str, NormalizationMode]:
    # Frames stay in [0, 1]: the camera encoder scales them itself.
    return {
        "VISUAL": NormalizationMode.IDENTITY,
        "STATE": NormalizationMode.MEAN_STD,
        "ENV": NormalizationMode.MEAN_STD,
        "ACTION": NormalizationMode.MEAN_STD,
    }


@dataclass
class VectorChunkConfig(PreTrainedConfig):
    """The settings every one-vector chunk policy has (see the module docstring).

    Args:
        horizon: Model steps per predicted chunk (the paper's T_pred, 30).
        n_action_steps: Steps of a chunk :meth:`select_action` executes before predicting again.
        inpaint_k_max: > 0: the committed command prefix (``observation.command_prefix``, with
            its mask) is an input, trained with 0 .. ``inpaint_k_max`` committed model steps.
        optimizer_lr / optimizer_weight_decay: AdamW's.
        scheduler_warmup_steps: linear warm-up, then cosine decay to 0 at the last step
            (diffusers' ``cosine`` schedule, as LeRobot's Diffusion Policy uses).
        vision_backbone: the camera encoder, ``"conv"`` or ``"resnet18"``
            (:mod:`ec2c_gym.policies.vision`).
        vision_keypoints: spatial-softmax keypoints a camera (2 features each).
        crop_ratio: the crop's share of the frame's height and width, in (0, 1].
        aux_state_dim: > 0: a linear head on the camera features predicts the task state
            (that many entries, ``observation.aux_task_state``, normalised), trained beside the
            chunk in training only: an auxiliary loss that makes the encoder localise what the
            task state holds. No input at inference.
        aux_state_weight: the auxiliary loss's weight beside the chunk's.
    """

    n_obs_steps: int = 1
    horizon: int = 30
    n_action_steps: int = 15
    inpaint_k_max: int = 0
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=_mean_std)
    optimizer_lr: float = 1e-3
    optimizer_weight_decay: float = 1e-4
    scheduler_warmup_steps: int = 100
    vision_backbone: str = "conv"
    vision_keypoints: int = 32
    crop_ratio: float = 0.9
    aux_state_dim: int = 0
    aux_state_weight: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_obs_steps != 1:
            raise ValueError(f"{self.type} takes one state vector: flatten the history into it")
        if not 1 <= self.n_action_steps <= self.horizon:
            raise ValueError(
                f"n_action_steps must be in 1..horizon ({self.horizon}), got {self.n_action_steps}"
            )
        if self.inpaint_k_max < 0:
            raise ValueError(f"inpaint_k_max must be >= 0, got {self.inpaint_k_max}")
        if self.vision_backbone not in VISION_BACKBONES:
            raise ValueError(
                f"vision_backbone must be one of {VISION_BACKBONES}, got {self.vision_backbone!r}"
            )
        if self.vision_keypoints < 1:
            raise ValueError(f"vision_keypoints must be >= 1, got {self.vision_keypoints}")
        if not 0.0 < self.crop_ratio <= 1.0:
            raise ValueError(f"crop_ratio must be in (0, 1], got {self.crop_ratio}")
        if self.aux_state_dim < 0 or self.aux_state_weight < 0:
            raise ValueError(
                f"aux_state_dim and aux_state_weight must be >= 0, got {self.aux_state_dim} "
                f"and {self.aux_state_weight}"
            )

    def get_optimizer_preset(self) -> FusedAdamWConfig:
        return FusedAdamWConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> DiffuserSchedulerConfig:
        return DiffuserSchedulerConfig(name="cosine", num_warmup_steps=self.scheduler_warmup_steps)

    def validate_features(self) -> None:
        if self.robot_state_feature is None:
            raise ValueError(f"{self.type} needs an observation.state input")
        if self.action_feature is None:
            raise ValueError(f"{self.type} needs an action output")
        if self.aux_state_dim and not self.image_features:
            raise ValueError(f"{self.type}: the auxiliary task-state head reads camera features")
        kinds = {ft.type for ft in self.input_features.values()}
        if not kinds <= {FeatureType.STATE, FeatureType.ENV, FeatureType.VISUAL}:
            raise ValueError(
                f"{self.type} takes STATE, ENV and VISUAL inputs, got {sorted(map(str, kinds))}"
            )

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.horizon))

    @property
    def reward_delta_indices(self) -> None:
        return None


def input_width(config: VectorChunkConfig) -> int:
    """The length of :func:`input_vector`."""
    width = config.robot_state_feature.shape[0]
    if config.env_state_feature is not None:
        width += config.env_state_feature.shape[0]
    width += image_width(config)
    if config.inpaint_k_max > 0:
        width += config.horizon * (config.action_feature.shape[0] + 1)
    return width


def input_vector(
    config: VectorChunkConfig, batch: dict[str, Any], vision: Any = None, images: Any = None
) -> Any:
    """The batch's input vectors ``(B, input_width)``, the cameras encoded by ``vision`` (an
    :class:`~ec2c_gym.policies.vision.ImageFeatures`) or given encoded as ``images``
    (``ValueError`` if an inpainting policy's batch lacks the prefix or its mask)."""
    import torch

    parts = [batch[STATE]]
    if config.env_state_feature is not None:
        parts.append(batch[ENV_STATE])
    if images is not None:
        parts.append(images)
    elif vision is not None:
        parts.append(vision(batch))
    if config.inpaint_k_max > 0:
        if PREFIX_KEY not in batch or MASK_KEY not in batch:
            raise ValueError(f"an inpainting policy needs {PREFIX_KEY} and {MASK_KEY}")
        parts += [batch[PREFIX_KEY].flatten(start_dim=1), batch[MASK_KEY]]
    return torch.cat(parts, dim=-1)


__all__ = ["ENV_STATE", "STATE", "VectorChunkConfig", "input_vector", "input_width"]
