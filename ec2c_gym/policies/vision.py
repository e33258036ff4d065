"""The camera encoders of the chunk policies (``chunk_mlp``, ``flow_chunk``, ``vision_act``).

One encoder a camera; :class:`ImageFeatures` concatenates their outputs into the input vector.
An encoder crops the frame ``(C, H, W)`` in [0, 1] to ``crop_ratio`` of its size (at random a
sample in training, the centre in evaluation: a policy should not read absolute pixel
positions that a camera's calibration error moves), scales it to [-1, 1] and returns
``2 x keypoints`` numbers: the expected image coordinates of ``keypoints`` feature maps under a
spatial softmax, then a linear layer of that width. Trunks: ``"conv"`` (the CPU default: 4
convolutions of 3 x 3, 16, 32, 32, 64 channels, the first three of stride 2, ReLU; a 96 x 96
frame's crop ends as 11 x 11 maps) and ``"resnet18"`` (torchvision's, BatchNorm replaced by
GroupNorm of 16 channels a group, no pretrained weights: the standard encoder, for a GPU).
Both are trained from scratch. Measured speeds and the choice: docs/policies.md.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor, nn

VISION_BACKBONES = ("conv", "resnet18")


class SpatialSoftmax(nn.Module):
    """Feature maps ``(B, C, h, w)`` -> the expected (x, y) of each map's softmax, ``(B, 2K)``."""

    def __init__(self, channels: int, keypoints: int) -> None:
        super().__init__()
        self.project = nn.Conv2d(channels, keypoints, kernel_size=1)

    def forward(self, maps: Tensor) -> Tensor:
        maps = self.project(maps)
        b, k, h, w = maps.shape
        attention = torch.softmax(maps.flatten(start_dim=2), dim=-1)
        ys = torch.linspace(-1.0, 1.0, h, device=maps.device, dtype=maps.dtype)
        xs = torch.linspace(-1.0, 1.0, w, device=maps.device, dtype=maps.dtype)
        grid_y, grid_x = torch.meshgrid(ys, xs, indexing="ij")
        x = (attention * grid_x.reshape(1, 1, -1)).sum(-1)
        y = (attention * grid_y.reshape(1, 1, -1)).sum(-1)
        return torch.stack([x, y], dim=-1).reshape(b, 2 * k)


def _conv_trunk(channels: int) -> tuple[nn.Module, int]:
    widths, strides = (16, 32, 32, 64), (2, 2, 2, 1)
    layers: list[nn.Module] = []
    for width, stride in zip(widths, strides, strict=True):
        layers += [nn.Conv2d(channels, width, 3, stride=stride, padding=1), nn.ReLU()]
        channels = width
    return nn.Sequential(*layers), channels


def _resnet18_trunk(channels: int) -> tuple[nn.Module, int]:
    import torchvision

    def group_norm(width: int) -> nn.Module:
        return nn.GroupNorm(width // 16, width)

    net = torchvision.models.resnet18(weights=None, norm_layer=group_norm)
    if channels != 3:
        net.conv1 = nn.Conv2d(channels, 64, 7, stride=2, padding=3, bias=False)
    return nn.Sequential(*list(net.children())[:-2]), 512


class CameraTrunk(nn.Module):
    """One camera's crop and trunk: ``(B, C, H, W)`` in [0, 1] -> feature maps ``(B, channels,
    h, w)`` (the maps ACT reads as tokens; :class:`CameraEncoder` pools them to keypoints)."""

    def __init__(self, shape: tuple[int, ...], backbone: str, crop: float) -> None:
        super().__init__()
        if backbone not in VISION_BACKBONES:
            raise ValueError(f"vision_backbone must be one of {VISION_BACKBONES}, got {backbone!r}")
        c, h, w = (int(v) for v in shape)
        self.crop = (max(8, round(h * crop)), max(8, round(w * crop)))
        self.trunk, self.channels = (_conv_trunk if backbone == "conv" else _resnet18_trunk)(c)

    def _cropped(self, images: Tensor) -> Tensor:
        b, _, h, w = images.shape
        ch, cw = self.crop
        if not self.training:
            top, left = (h - ch) // 2, (w - cw) // 2
            return images[:, :, top : top + ch, left : left + cw]
        tops = torch.randint(0, h - ch + 1, (b,), device=images.device)
        lefts = torch.randint(0, w - cw + 1, (b,), device=images.device)
        rows = tops[:, None] + torch.arange(ch, device=images.device)[None]
        cols = lefts[:, None] + torch.arange(cw, device=images.device)[None]
        index = torch.arange(b, device=images.device)[:, None, None]
        return images.permute(0, 2, 3, 1)[index, rows[:, :, None], cols[:, None, :]].permute(
            0, 3, 1, 2
        )

    def forward(self, images: Tensor) -> Tensor:
        return self.trunk(self._cropped(images) * 2.0 - 1.0)


class CameraEncoder(CameraTrunk):
    """One camera: crop, trunk, spatial softmax, linear (see the module docstring)."""

    def __init__(self, shape: tuple[int, ...], backbone: str, keypoints: int, crop: float):
        super().__init__(shape, backbone, crop)
        self.keypoints = SpatialSoftmax(self.channels, keypoints)
        self.out = nn.Linear(2 * keypoints, 2 * keypoints)
        self.width = 2 * keypoints
        self.feature_dim = self.width  # the name LeRobot's Diffusion model reads

    def forward(self, images: Tensor) -> Tensor:
        return self.out(self.keypoints(super().forward(images)))


def image_width(config: Any) -> int:
    """The length of :class:`ImageFeatures`' output: 2 numbers a keypoint, each camera."""
    return 2 * config.vision_keypoints * len(config.image_features)


class ImageFeatures(nn.Module):
    """Every camera of ``config.image_features``, encoded and concatenated ``(B, width)``."""

    def __init__(self, config: Any) -> None:
        super().__init__()
        self.keys = sorted(config.image_features)
        self.encoders = nn.ModuleDict(
            {
                key.replace(".", "_"): CameraEncoder(
                    config.image_features[key].shape,
                    config.vision_backbone,
                    config.vision_keypoints,
                    config.crop_ratio,
                )
                for key in self.keys
            }
        )
        self.width = image_width(config)

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        return torch.cat(
            [self.encoders[key.replace(".", "_")](batch[key]) for key in self.keys], dim=-1
        )


__all__ = [
    "VISION_BACKBONES",
    "CameraEncoder",
    "CameraTrunk",
    "ImageFeatures",
    "SpatialSoftmax",
    "image_width",
]
