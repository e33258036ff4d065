"""Configuration of :class:`~ec2c_gym.policies.flow_chunk.modeling_flow_chunk.FlowChunkPolicy`.

Registered with LeRobot as policy type ``"flow_chunk"``. The defaults are sized for one CPU core
(``scripts/bench_policy.py`` measures them): a residual MLP of 3 blocks of width 512 as the
velocity field over the whole flattened chunk, 10 Euler steps at inference, pi0's Beta(1.5, 1)
distribution of the noise fraction, AdamW 1e-3 with a cosine decay, MEAN_STD normalisation (as
``chunk_mlp``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, NormalizationMode
from lerobot.optim.optimizers import AdamWConfig
from lerobot.optim.schedulers import DiffuserSchedulerConfig


def _mean_std() -> dict[str, NormalizationMode]:
    return {
        "STATE": NormalizationMode.MEAN_STD,
        "ENV": NormalizationMode.MEAN_STD,
        "ACTION": NormalizationMode.MEAN_STD,
    }


@PreTrainedConfig.register_subclass("flow_chunk")
@dataclass
class FlowChunkConfig(PreTrainedConfig):
    """A flow-matching action-chunk policy: a velocity field, conditioned on the observation,
    carries Gaussian noise to a chunk of commands in a few ODE steps, so that a multimodal
    chunk distribution is sampled rather than averaged (the MLP regressor's failure).

    Args:
        horizon: Model steps per predicted chunk (the paper's T_pred, 30).
        n_action_steps: Steps of a chunk :meth:`select_action` executes before predicting again.
        hidden_dim: Width of the residual blocks.
        n_blocks: Residual blocks (LayerNorm, Linear, GELU, Linear; the observation and the
            time embedding enter every block).
        time_embed_dim: Sinusoidal embedding of the flow time t in [0, 1].
        num_inference_steps: Euler steps from t = 0 (noise) to t = 1 (the chunk).
        time_beta: (a, b) of the Beta distribution training draws the noise fraction 1 - t
            from; pi0's (1.5, 1) weights the noisier times, where the chunk's mode is chosen.
        inpaint_k_max: > 0: the committed command prefix and its mask are inputs, trained
            with 0 .. ``inpaint_k_max`` committed model steps, and at inference the committed
            rows of the flow's state are held on the straight path from their noise to the
            prefix (replacement inpainting); 0: no prefix.
        optimizer_lr / optimizer_weight_decay: AdamW's.
        scheduler_warmup_steps: linear warm-up, then cosine decay to 0 at the last step.
    """

    n_obs_steps: int = 1
    horizon: int = 30
    n_action_steps: int = 15
    hidden_dim: int = 512
    n_blocks: int = 3
    time_embed_dim: int = 64
    num_inference_steps: int = 10
    time_beta: tuple[float, float] = (1.5, 1.0)
    inpaint_k_max: int = 0
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=_mean_std)
    optimizer_lr: float = 1e-3
    optimizer_weight_decay: float = 1e-4
    scheduler_warmup_steps: int = 100

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_obs_steps != 1:
            raise ValueError("flow_chunk takes one state vector: flatten the history into it")
        if not 1 <= self.n_action_steps <= self.horizon:
            raise ValueError(
                f"n_action_steps must be in 1..horizon ({self.horizon}), got {self.n_action_steps}"
            )
        for name in ("hidden_dim", "n_blocks", "num_inference_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.time_embed_dim < 2 or self.time_embed_dim % 2:
            raise ValueError(f"time_embed_dim must be even and >= 2, got {self.time_embed_dim}")
        if len(self.time_beta) != 2 or min(self.time_beta) <= 0:
            raise ValueError(f"time_beta must be two positive numbers, got {self.time_beta}")
        if self.inpaint_k_max < 0:
            raise ValueError(f"inpaint_k_max must be >= 0, got {self.inpaint_k_max}")

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> DiffuserSchedulerConfig:
        return DiffuserSchedulerConfig(name="cosine", num_warmup_steps=self.scheduler_warmup_steps)

    def validate_features(self) -> None:
        if self.robot_state_feature is None:
            raise ValueError("flow_chunk needs an observation.state input")
        if self.image_features:
            raise ValueError("flow_chunk takes no images: use the task state")
        if self.action_feature is None:
            raise ValueError("flow_chunk needs an action output")
        kinds = {ft.type for ft in self.input_features.values()}
        if not kinds <= {FeatureType.STATE, FeatureType.ENV}:
            raise ValueError(
                f"flow_chunk takes STATE and ENV inputs, got {sorted(map(str, kinds))}"
            )

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.horizon))

    @property
    def reward_delta_indices(self) -> None:
        return None
