"""LeRobot's ACT with the project's camera trunk (:class:`VisionACTConfig`).

The policy is LeRobot's ``ACTPolicy`` (its transformer, its loss, its chunk queue); only the two
modules that read images are replaced: the backbone, whose ``{"feature_map": maps}`` output ACT
flattens into one token a map cell, becomes a :class:`~ec2c_gym.policies.vision.CameraTrunk`
(crop, [-1, 1], convolutions) whose maps are average-pooled to the grid LeRobot's ResNet gives
on the same crop (a cell per 32 pixels, per 16 with ``replace_final_stride_with_dilation``:
3 x 3 tokens for a 96 x 96 frame), and the 1 x 1 projection of the maps to ``dim_model`` takes
the trunk's channels. ACT's optimizer gives the backbone ``optimizer_lr_backbone``; the trunk
is trained from scratch, so :class:`VisionACTConfig` defaults it to ACT's main rate.
"""

from __future__ import annotations

import math
from typing import Any

from lerobot.policies.act.modeling_act import ACTPolicy
from torch import Tensor, nn

from ec2c_gym.policies.vision import CameraTrunk
from ec2c_gym.policies.vision_act.configuration_vision_act import VisionACTConfig


class FeatureMaps(nn.Module):
    """A :class:`CameraTrunk` behind the interface of ACT's backbone, pooled to ``grid``."""

    def __init__(self, trunk: CameraTrunk, grid: tuple[int, int]) -> None:
        super().__init__()
        self.trunk = trunk
        self.pool = nn.AdaptiveAvgPool2d(grid)

    def forward(self, images: Tensor) -> dict[str, Tensor]:
        return {"feature_map": self.pool(self.trunk(images))}


class VisionACTPolicy(ACTPolicy):
    """ACT reading its cameras through the project's trunk (see the module docstring)."""

    config_class = VisionACTConfig
    name = "vision_act"

    def __init__(self, config: VisionACTConfig, **kwargs: Any) -> None:
        # ACT builds its torchvision ResNet here (without weights); it is replaced at once.
        super().__init__(config, **kwargs)
        if config.image_features:
            shape = next(iter(config.image_features.values())).shape
            trunk = CameraTrunk(shape, config.camera_trunk, config.crop_ratio)
            # The token count of LeRobot's ACT at this frame size: the transformer's cost grows
            # with it (121 tokens of the conv trunk's maps trained at 1 step/s, 9 at 6).
            stride = 16 if config.replace_final_stride_with_dilation else 32
            grid = (math.ceil(trunk.crop[0] / stride), math.ceil(trunk.crop[1] / stride))
            self.model.backbone = FeatureMaps(trunk, grid)
            self.model.encoder_img_feat_input_proj = nn.Conv2d(
                trunk.channels, config.dim_model, kernel_size=1
            )


__all__ = ["FeatureMaps", "VisionACTPolicy"]
