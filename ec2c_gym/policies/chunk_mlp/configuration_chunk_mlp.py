"""Configuration of :class:`~ec2c_gym.policies.chunk_mlp.modeling_chunk_mlp.ChunkMLPPolicy`.

Registered with LeRobot as policy type ``"chunk_mlp"`` (module names follow LeRobot's plugin
convention, ``configuration_`` / ``modeling_`` / ``processor_<type>``, so LeRobot's factories find
the policy class and its processors from the type name).
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from ec2c_gym.policies.vector_input import VectorChunkConfig


@PreTrainedConfig.register_subclass("chunk_mlp")
@dataclass
class ChunkMLPConfig(VectorChunkConfig):
    """A multilayer perceptron from one state vector (history flattened) and the task state to a
    whole action chunk: the fast CPU baseline for sweeps. The chunk, the prefix, the
    normalisation and the optimizer are
    :class:`~ec2c_gym.policies.vector_input.VectorChunkConfig`'s.

    Args:
        hidden_dims: Widths of the hidden layers (3 x 512: 0.65 M parameters for PlugClear).
        dropout: Dropout after every hidden layer.
    """

    hidden_dims: tuple[int, ...] = (512, 512, 512)
    dropout: float = 0.0
