"""The ``vision_act`` policy type, laid out as LeRobot lays out its own (configuration_,
modeling_, processor_): LeRobot's ACT with its cameras read by the project's trunk (a CPU-sized
convolution stack, or ResNet-18 with GroupNorm), trained from scratch."""

from ec2c_gym.policies.vision_act.configuration_vision_act import VisionACTConfig
from ec2c_gym.policies.vision_act.modeling_vision_act import VisionACTPolicy

__all__ = ["VisionACTConfig", "VisionACTPolicy"]
