"""Configuration of :class:`~ec2c_gym.policies.vision_act.modeling_vision_act.VisionACTPolicy`.

Registered with LeRobot as policy type ``"vision_act"``: every field of LeRobot's
``ACTConfig``, and the camera trunk that replaces its torchvision ResNet. LeRobot's ACT builds a
ResNet with frozen BatchNorm statistics and expects pretrained weights, which cannot be
downloaded here; from scratch and on a CPU the trunks of :mod:`ec2c_gym.policies.vision` are
the ones that train (``docs/policies.md``). Its optimizer is ACT's AdamW preset, fused
(:mod:`ec2c_gym.policies.optimizer`).
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.act.configuration_act import ACTConfig

from ec2c_gym.policies.optimizer import FusedAdamWConfig
from ec2c_gym.policies.vision import VISION_BACKBONES


@PreTrainedConfig.register_subclass("vision_act")
@dataclass
class VisionACTConfig(ACTConfig):
    """LeRobot's ACT whose cameras are read by one of the project's trunks.

    Args:
        camera_trunk: ``"conv"`` (4 convolutions, the CPU default) or ``"resnet18"`` (GroupNorm,
            for a GPU); its feature maps are ACT's image tokens, one shared trunk for every
            camera, as in LeRobot's ACT.
        crop_ratio: The share of each side a frame is cropped to (at random in training, the
            centre in evaluation).
        optimizer_lr_backbone: The trunk's learning rate: ACT's main one (LeRobot gives its
            pretrained ResNet a rate of its own; this trunk is trained from scratch).
    """

    camera_trunk: str = "conv"
    crop_ratio: float = 0.9
    optimizer_lr_backbone: float = ACTConfig.optimizer_lr

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.camera_trunk not in VISION_BACKBONES:
            raise ValueError(
                f"camera_trunk must be one of {VISION_BACKBONES}, got {self.camera_trunk!r}"
            )
        if not 0.0 < self.crop_ratio <= 1.0:
            raise ValueError(f"crop_ratio must be in (0, 1], got {self.crop_ratio}")
        shapes = {tuple(f.shape) for f in self.image_features.values()}
        if len(shapes) > 1:
            raise ValueError(f"the cameras share one trunk and need one size, got {sorted(shapes)}")

    def get_optimizer_preset(self) -> FusedAdamWConfig:
        """ACT's AdamW preset (its learning rate and weight decay), fused."""
        return FusedAdamWConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)


__all__ = ["VisionACTConfig"]
