"""The four backbones at their CPU-sized defaults, built from a training view.

:data:`BACKBONES` are ``mlp`` (:class:`~ec2c_gym.policies.ChunkMLPPolicy`, 3 x 512 GELU, AdamW
1e-3), ``act`` (LeRobot's ACT: dim 128, feed-forward 512, 2 encoder / 1 decoder layers, no VAE,
no pretrained backbone; with cameras :class:`~ec2c_gym.policies.VisionACTPolicy`),
``diffusion`` (:class:`~ec2c_gym.policies.InpaintDiffusionPolicy`: U-Net (64, 128, 256), DDIM
10 of 100 steps, Adam 1e-3) and ``flow``
(:class:`~ec2c_gym.policies.FlowChunkPolicy`: flow matching, a residual MLP of 3 x 512, 10 Euler
steps, AdamW 1e-3). :func:`build_config` makes a backbone's LeRobot config for a view's
features (with the committed-prefix input when ``inpaint_k_max > 0``; default
:data:`INPAINT_K_MAX`) and :func:`policy_class` its class; an unknown backbone, or inpainting
with ``act``, raises ``ValueError``. All but ``diffusion`` take the state history flattened
(:func:`flattens_history`; it takes ``(T_obs, d)`` rows); :func:`model_horizon` is :data:`T_PRED`
rows (32 for the U-Net). Inputs and targets are normalised by mean and std (floored), for
``diffusion`` to [-1, 1] by min and max. The defaults table and why: ``docs/policies.md``.
"""

from __future__ import annotations

from typing import Any

#: Backbone names, in documentation order.
BACKBONES = ("mlp", "act", "diffusion", "flow")
#: Rows the executor runs per chunk (the paper's T_pred).
T_PRED = 30
#: Committed model steps drawn in training with inpainting (0.5 s at 20 Hz).
INPAINT_K_MAX = 10


def model_horizon(backbone: str) -> int:
    """Rows the backbone predicts: the U-Net needs a multiple of 2^3."""
    return 32 if backbone == "diffusion" else T_PRED


def flattens_history(backbone: str) -> bool:
    """Whether the backbone takes the state history as one vector."""
    return backbone in ("mlp", "act", "flow")


def samples_noise(backbone: str) -> bool:
    """Whether the backbone generates its chunk from noise (seeded per episode at evaluation)."""
    return backbone in ("diffusion", "flow")


def build_config(
    backbone: str,
    view: Any,
    obs_history: int,
    inpaint_k_max: int,
    vision_backbone: str = "conv",
    device: str = "cpu",
    aux_state_weight: float = 0.0,
) -> Any:
    """The LeRobot config of ``backbone`` for ``view``'s features (prefix feature added;
    ``vision_backbone``: the camera encoder of ``mlp`` and ``flow``; ``device``: a resolved torch
    device, where LeRobot's preprocessor puts every batch; ``aux_state_weight`` > 0: the MLP's
    auxiliary task-state loss, as wide as the view's ``aux_stats``)."""
    from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature

    from ec2c_gym.policies.prefix import PREFIX_KEY

    inputs = dict(view.input_features)
    if inpaint_k_max > 0:
        inputs[PREFIX_KEY] = PolicyFeature(FeatureType.STATE, view.output_features["action"].shape)
    common = {"input_features": inputs, "output_features": view.output_features, "device": device}
    if backbone == "mlp":
        from ec2c_gym.policies.chunk_mlp.configuration_chunk_mlp import ChunkMLPConfig

        aux: dict[str, Any] = {}
        if aux_state_weight:
            dim = len(view.aux_stats["mean"])
            aux = {"aux_state_dim": dim, "aux_state_weight": float(aux_state_weight)}
        return ChunkMLPConfig(
            horizon=T_PRED,
            inpaint_k_max=inpaint_k_max,
            vision_backbone=vision_backbone,
            **aux,
            **common,
        )
    if backbone == "diffusion":
        from ec2c_gym.policies.inpaint_diffusion.configuration_inpaint_diffusion import (
            InpaintDiffusionConfig,
        )

        images = [f.shape for f in inputs.values() if f.type is FeatureType.VISUAL]
        vision: dict[str, Any] = {}
        if images and vision_backbone == "conv":
            norm = InpaintDiffusionConfig().normalization_mapping
            vision = {
                "image_encoder": "conv",
                "normalization_mapping": {**norm, "VISUAL": NormalizationMode.IDENTITY},
            }
        elif images:  # LeRobot's ResNet-18 with GroupNorm, from scratch, cropped to 90 %
            _, h, w = images[0]
            vision = {"crop_shape": (round(0.9 * h), round(0.9 * w))}
        return InpaintDiffusionConfig(
            n_obs_steps=obs_history, inpaint_k_max=inpaint_k_max, **vision, **common
        )
    if backbone == "flow":
        from ec2c_gym.policies.flow_chunk.configuration_flow_chunk import FlowChunkConfig

        return FlowChunkConfig(
            horizon=T_PRED,
            inpaint_k_max=inpaint_k_max,
            vision_backbone=vision_backbone,
            **common,
        )
    if backbone == "act":
        return _act_config(inpaint_k_max, vision_backbone, common)
    raise ValueError(f"backbone must be one of {BACKBONES}, got {backbone!r}")


def _act_config(inpaint_k_max: int, vision_backbone: str, common: dict[str, Any]) -> Any:
    """LeRobot's ACT at the CPU size; with cameras, ``vision_act`` (the project's trunk,
    trained from scratch at ACT's main learning rate, the frames scaled by the trunk)."""
    from lerobot.configs.types import FeatureType, NormalizationMode
    from lerobot.policies.act.configuration_act import ACTConfig

    if inpaint_k_max > 0:
        raise ValueError("inpainting is built into every backbone but ACT")
    mean_std = NormalizationMode.MEAN_STD
    norm = {"VISUAL": mean_std, "STATE": mean_std, "ENV": mean_std, "ACTION": mean_std}
    size: dict[str, Any] = {
        "chunk_size": T_PRED,
        "n_action_steps": 15,
        "dim_model": 128,
        "dim_feedforward": 512,
        "n_encoder_layers": 2,
        "n_decoder_layers": 1,
        "use_vae": False,
        "pretrained_backbone_weights": None,
    }
    if not any(f.type is FeatureType.VISUAL for f in common["input_features"].values()):
        return ACTConfig(normalization_mapping=norm, **size, **common)
    from ec2c_gym.policies.vision_act.configuration_vision_act import VisionACTConfig

    return VisionACTConfig(
        camera_trunk=vision_backbone,
        normalization_mapping={**norm, "VISUAL": NormalizationMode.IDENTITY},
        **size,
        **common,
    )


def policy_class(config: Any) -> Any:
    """The LeRobot policy class of ``config`` (LeRobot's factory; importing this package
    registered ``chunk_mlp``, ``inpaint_diffusion``, ``flow_chunk`` and ``vision_act``)."""
    from lerobot.policies.factory import get_policy_class

    return get_policy_class(config.type)


__all__ = [
    "BACKBONES",
    "INPAINT_K_MAX",
    "T_PRED",
    "build_config",
    "model_horizon",
    "policy_class",
    "samples_noise",
]
