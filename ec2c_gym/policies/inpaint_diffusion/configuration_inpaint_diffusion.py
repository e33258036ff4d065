"""Configuration of the Diffusion Policy with latency-adaptive inpainting.

Registered with LeRobot as policy type ``"inpaint_diffusion"``; a :class:`DiffusionConfig`
subclass, so LeRobot's Diffusion processors serve it. Defaults are sized for one CPU core
(``benchmarks/bench_policy.py`` measures them): U-Net ``down_dims`` (64, 128, 256), DDIM with 10
inference steps of 100 training steps, horizon 32 (a multiple of 2^3; the runner executes the
paper's T_pred = 30 first rows), MIN_MAX normalisation of state, task state and action (the
range LeRobot's sampler clips to), learning rate 1e-3 (LeRobot's default, 1e-4, is for far
longer training than a CPU affords; see ``optimizer_lr``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import NormalizationMode
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig


def _normalization() -> dict[str, NormalizationMode]:
    # LeRobot's Diffusion convention: actions scaled to [-1, 1] (MIN_MAX), the range the
    # sampler clips its samples to (clip_sample); a MEAN_STD action would be clipped at one
    # standard deviation. The state (and so the committed prefix, a STATE input normalised
    # with the action statistics) and the task state are scaled the same way.
    return {
        "VISUAL": NormalizationMode.MEAN_STD,
        "STATE": NormalizationMode.MIN_MAX,
        "ENV": NormalizationMode.MIN_MAX,
        "ACTION": NormalizationMode.MIN_MAX,
    }


@PreTrainedConfig.register_subclass("inpaint_diffusion")
@dataclass
class InpaintDiffusionConfig(DiffusionConfig):
    """LeRobot's :class:`DiffusionConfig` plus the committed-prefix conditioning.

    Args (beyond DiffusionConfig's):
        inpaint_k_max: > 0: the noise-prediction network takes the committed command prefix
            and its mask as extra input channels, trained with 0 .. ``inpaint_k_max``
            committed model steps per sample; 0: plain Diffusion Policy.

    Differences from the stock policy, each documented in ``modeling_inpaint_diffusion``: the
    action window starts at the current step (``action_delta_indices`` 0 .. horizon-1, as the
    chunk executor's), the task state and the cameras are the current frame only (T_img = 1),
    and :meth:`predict_action_chunk` returns the whole horizon.
    """

    n_obs_steps: int = 1
    horizon: int = 32
    n_action_steps: int = 15
    drop_n_last_frames: int = 0
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=_normalization)
    down_dims: tuple[int, ...] = (64, 128, 256)
    noise_scheduler_type: str = "DDIM"
    num_train_timesteps: int = 100
    num_inference_steps: int | None = 10
    do_mask_loss_for_padding: bool = True
    # LeRobot's 1e-4 is for 100 k+ GPU steps; the CPU budget here is 3,000. At 3,000 steps on
    # the PlugClear demonstrations, 1e-3 reached a validation loss of 0.0074 against 0.0185 and
    # a first-row error of 5.3 mm against 22.5 mm (median, held-out windows).
    optimizer_lr: float = 1e-3
    inpaint_k_max: int = 10
    #: The camera encoder: ``"lerobot"`` (LeRobot's ``DiffusionRgbEncoder``: its
    #: ``vision_backbone``, ResNet-18 by default, for a GPU) or ``"conv"`` (the CPU encoder of
    #: :mod:`ec2c_gym.policies.vision`, with ``spatial_softmax_num_keypoints`` keypoints and
    #: ``crop_ratio``); frames in [0, 1] for ``"conv"`` (VISUAL normalised IDENTITY).
    image_encoder: str = "lerobot"
    crop_ratio: float = 0.9

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.image_encoder not in ("lerobot", "conv"):
            raise ValueError(f"image_encoder must be lerobot or conv, got {self.image_encoder!r}")
        if self.inpaint_k_max < 0:
            raise ValueError(f"inpaint_k_max must be >= 0, got {self.inpaint_k_max}")
        if self.clip_sample and self.normalization_mapping.get("ACTION") is not (
            NormalizationMode.MIN_MAX
        ):
            raise ValueError(
                "clip_sample clips samples to [-1, 1]: normalise the action with MIN_MAX "
                "(or set clip_sample=False)"
            )
        if self.use_separate_rgb_encoder_per_camera:
            raise ValueError("inpaint_diffusion shares one image encoder across cameras")

    @property
    def observation_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.horizon))
