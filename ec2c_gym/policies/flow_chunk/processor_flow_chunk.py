"""LeRobot's pre- and post-processors for ``flow_chunk`` (found by LeRobot's factory by name)."""

from __future__ import annotations

from typing import Any

from ec2c_gym.policies.flow_chunk.configuration_flow_chunk import FlowChunkConfig


def make_flow_chunk_pre_post_processors(
    config: FlowChunkConfig, dataset_stats: dict[str, dict[str, Any]] | None = None
) -> tuple[Any, Any]:
    """Normalise inputs and targets, batch and move to the device; unnormalise the chunk (the
    pipeline of LeRobot's Diffusion Policy: the prefix, an input feature, is normalised with
    it)."""
    from lerobot.policies.diffusion.processor_diffusion import make_diffusion_pre_post_processors

    return make_diffusion_pre_post_processors(config, dataset_stats=dataset_stats)
