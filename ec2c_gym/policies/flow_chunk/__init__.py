"""The ``flow_chunk`` policy type, laid out as LeRobot lays out its own (configuration_,
modeling_, processor_): a conditional flow-matching chunk policy (pi0's objective) at a CPU
size, with the committed-prefix conditioning of latency-adaptive inpainting."""

from ec2c_gym.policies.flow_chunk.configuration_flow_chunk import FlowChunkConfig
from ec2c_gym.policies.flow_chunk.modeling_flow_chunk import FlowChunkPolicy

__all__ = ["FlowChunkConfig", "FlowChunkPolicy"]
