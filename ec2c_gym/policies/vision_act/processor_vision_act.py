"""LeRobot's pre- and post-processors for ``vision_act`` (found by LeRobot's factory by name)."""

from __future__ import annotations

from typing import Any

from ec2c_gym.policies.vision_act.configuration_vision_act import VisionACTConfig


def make_vision_act_pre_post_processors(
    config: VisionACTConfig, dataset_stats: dict[str, dict[str, Any]] | None = None
) -> tuple[Any, Any]:
    """ACT's own pipeline: normalise, batch, move to the device; unnormalise the chunk."""
    from lerobot.policies.act.processor_act import make_act_pre_post_processors

    return make_act_pre_post_processors(config, dataset_stats=dataset_stats)


__all__ = ["make_vision_act_pre_post_processors"]
