"""A multilayer-perceptron action-chunk policy, LeRobot-compatible (``PreTrainedPolicy``).

Input: ``observation.state`` (one vector; a history is flattened into it by the training view),
``observation.environment_state`` when configured, the cameras (``observation.images.*``,
encoded by :mod:`ec2c_gym.policies.vision`), and with ``inpaint_k_max > 0`` the committed
command prefix and its mask (:mod:`ec2c_gym.policies.prefix`). Output: the whole chunk
``(horizon, action_dim)`` in normalised units (LeRobot's postprocessor unnormalises it). Trained
by mean-squared error over the rows that are inside the episode (``action_is_pad`` false); with
``aux_state_dim``, plus ``aux_state_weight`` times the error of a linear head that predicts the
normalised task state (``observation.aux_task_state``) from the camera features, in training mode
only (the validation loss is the chunk's alone).
"""

from __future__ import annotations

from collections import deque

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn

from ec2c_gym.datasets.training_view import AUX_STATE
from ec2c_gym.policies.chunk_mlp.configuration_chunk_mlp import ChunkMLPConfig
from ec2c_gym.policies.queue import ChunkQueue
from ec2c_gym.policies.vector_input import input_vector, input_width
from ec2c_gym.policies.vision import ImageFeatures


class ChunkMLPPolicy(ChunkQueue, PreTrainedPolicy):
    """See :class:`~ec2c_gym.policies.chunk_mlp.configuration_chunk_mlp.ChunkMLPConfig`."""

    config_class = ChunkMLPConfig
    name = "chunk_mlp"

    def __init__(self, config: ChunkMLPConfig, **kwargs) -> None:
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.vision = ImageFeatures(config) if config.image_features else None
        width = input_width(config)
        layers: list[nn.Module] = []
        for hidden in config.hidden_dims:
            layers += [nn.Linear(width, hidden), nn.GELU(), nn.Dropout(config.dropout)]
            width = hidden
        layers.append(nn.Linear(width, config.horizon * config.action_feature.shape[0]))
        self.net = nn.Sequential(*layers)
        self.aux = None
        if config.aux_state_dim and self.vision is not None:  # validate_features: cameras
            self.aux = nn.Linear(self.vision.width, config.aux_state_dim)
        self._queue: deque[Tensor] = deque(maxlen=config.n_action_steps)

    def get_optim_params(self) -> dict:
        return self.parameters()

    def _chunk(self, batch: dict[str, Tensor], images: Tensor | None = None) -> Tensor:
        out = self.net(input_vector(self.config, batch, self.vision, images))
        return out.reshape(out.shape[0], self.config.horizon, -1)

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        images = self.vision(batch) if self.vision is not None else None
        err = (self._chunk(batch, images) - batch["action"]).pow(2).mean(-1)
        valid = (~batch["action_is_pad"]).to(err.dtype)
        loss = (err * valid).sum() / valid.sum().clamp(min=1.0)
        info = {"mse": loss.item()}
        if self.training and self.aux is not None and AUX_STATE in batch:
            aux = (self.aux(images) - batch[AUX_STATE]).pow(2).mean()
            info["aux_mse"] = aux.item()
            loss = loss + self.config.aux_state_weight * aux
        return loss, info

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        self.eval()
        return self._chunk(batch)
