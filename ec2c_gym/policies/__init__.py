"""LeRobot-compatible chunk policies, their training and evaluation (needs ``ec2c-gym[lerobot]``).

* :class:`ChunkMLPPolicy` (``chunk_mlp``): the fast CPU baseline;
  :class:`InpaintDiffusionPolicy` (``inpaint_diffusion``): LeRobot's Diffusion Policy with the
  paper's latency-adaptive inpainting; :class:`FlowChunkPolicy` (``flow_chunk``): conditional
  flow matching (pi0's objective) at a CPU size; LeRobot's ACT at a CPU size
  (:mod:`.backbones`), as :class:`VisionACTPolicy` (``vision_act``) with cameras. Importing
  this package registers the four policy types with LeRobot,
  so ``from_pretrained``, ``make_pre_post_processors`` and LeRobot's factories find them by
  name.
* :func:`ec2c_gym.policies.train.train` (``ec2c-gym train``),
  :func:`ec2c_gym.policies.evaluate.evaluate` (``ec2c-gym eval``),
  :class:`CheckpointPolicy` (a trained checkpoint as a chunk policy for
  :class:`~ec2c_gym.chunking.runner.ChunkRunner`), :class:`PolicySpec` (what a checkpoint carries).
"""

from ec2c_gym.policies.checkpoint import CheckpointPolicy, load_checkpoint
from ec2c_gym.policies.chunk_mlp.configuration_chunk_mlp import ChunkMLPConfig
from ec2c_gym.policies.chunk_mlp.modeling_chunk_mlp import ChunkMLPPolicy
from ec2c_gym.policies.flow_chunk.configuration_flow_chunk import FlowChunkConfig
from ec2c_gym.policies.flow_chunk.modeling_flow_chunk import FlowChunkPolicy
from ec2c_gym.policies.inpaint_diffusion.configuration_inpaint_diffusion import (
    InpaintDiffusionConfig,
)
from ec2c_gym.policies.inpaint_diffusion.modeling_inpaint_diffusion import InpaintDiffusionPolicy
from ec2c_gym.policies.spec import PolicySpec
from ec2c_gym.policies.vision_act.configuration_vision_act import VisionACTConfig
from ec2c_gym.policies.vision_act.modeling_vision_act import VisionACTPolicy

__all__ = [
    "CheckpointPolicy",
    "ChunkMLPConfig",
    "ChunkMLPPolicy",
    "FlowChunkConfig",
    "FlowChunkPolicy",
    "InpaintDiffusionConfig",
    "InpaintDiffusionPolicy",
    "PolicySpec",
    "VisionACTConfig",
    "VisionACTPolicy",
    "load_checkpoint",
]
