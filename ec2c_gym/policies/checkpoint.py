"""A trained checkpoint, loaded, as a chunk policy for :class:`~ec2c_gym.chunking.ChunkRunner`.

A checkpoint folder (``ec2c-gym train``'s ``<out>/pretrained_model``) holds LeRobot's
``config.json`` and ``model.safetensors``, LeRobot's processor pipelines (normalisation with the
training statistics) and ``ec2c_policy.json`` (:class:`~ec2c_gym.policies.spec.PolicySpec`).
:class:`CheckpointPolicy` turns an env observation into the batch the policy was trained on
(the env must observe what training saw: :meth:`PolicySpec.env_kwargs`), and the normalised
chunk back into absolute commands: ``t_pred`` rows on the executor's grid.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ec2c_gym.policies.backbones import samples_noise
from ec2c_gym.policies.prefix import MASK_KEY, PREFIX_KEY, pad_to_horizon
from ec2c_gym.policies.spec import PolicySpec
from ec2c_gym.robot.config import camera_feature


def save_checkpoint(folder: Path, policy: Any, pre: Any, post: Any, spec: PolicySpec) -> None:
    """Writes the policy, its processors and its spec into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    policy.save_pretrained(folder)
    pre.save_pretrained(folder)
    post.save_pretrained(folder)
    spec.save(folder)


def load_checkpoint(folder: str | Path, device: str = "cpu") -> tuple[Any, Any, Any, PolicySpec]:
    """``(policy, preprocessor, postprocessor, spec)`` of a checkpoint folder, on ``device`` (a
    resolved torch device: :func:`~ec2c_gym.torch_device.resolve_device`), wherever it was
    trained."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import make_pre_post_processors

    from ec2c_gym.policies.backbones import policy_class

    folder = Path(folder)
    spec = PolicySpec.load(folder)
    config = PreTrainedConfig.from_pretrained(folder)
    config.device = device
    policy = policy_class(config).from_pretrained(folder, config=config)
    policy.to(device)
    policy.eval()
    overrides = {"device_processor": {"device": device}}
    pre, post = make_pre_post_processors(
        config, pretrained_path=str(folder), preprocessor_overrides=overrides
    )
    return policy, pre, post, spec


class CheckpointPolicy:
    """A checkpoint as a chunk policy ``policy(obs, prefix=None, mask=None) -> (t_pred, D)``.

    The sampling noise of the diffusion and flow backbones comes from a generator reseeded at
    every :meth:`reset` with ``seed``, so an episode replays exactly. ``uses_prefix`` tells the
    runner that the policy takes the committed prefix: outside ``"inpaint"`` mode it is given
    nothing committed (the current command repeated, mask 0: k = 0).

    Args:
        folder: the checkpoint folder, or an already loaded ``load_checkpoint`` tuple.
        seed: seed of the sampling noise (drawn on the CPU, so a chunk does not depend on the
            device's generator).
        device: a resolved torch device the policy runs on.
    """

    def __init__(
        self,
        folder: str | Path | tuple[Any, Any, Any, PolicySpec],
        seed: int = 0,
        device: str = "cpu",
    ):
        import torch

        loaded = folder if isinstance(folder, tuple) else load_checkpoint(folder, device)
        self.policy, self.pre, self.post, self.spec = loaded
        self.uses_prefix = self.spec.inpaint_k_max > 0
        self.seed = int(seed)
        self._torch = torch
        self._generator = torch.Generator().manual_seed(self.seed)
        self._row_generators: dict[int, Any] = {}
        feats = self.policy.config.input_features
        self._state_dim = int(np.prod(feats["observation.state"].shape))
        if not self.spec.flatten_history:
            self._state_dim *= self.spec.obs_history

    def reset(self, env: Any = None, obs: Any = None, info: Any = None) -> None:
        self.policy.reset()
        self._generator.manual_seed(self.seed)

    def batch(self, obs: dict[str, Any], prefix: Any = None, mask: Any = None) -> dict[str, Any]:
        """The unnormalised batch (of one) of an observation, as training built it (``prefix``
        already relative to the anchor for a relative policy)."""
        torch, spec = self._torch, self.spec
        state = np.asarray(obs["state"], dtype=np.float32)
        if state.shape != (self._state_dim,):
            raise ValueError(
                f"the observation's state has shape {state.shape}, the policy needs "
                f"({self._state_dim},): make the env with {spec.env_kwargs()}"
            )
        if not spec.flatten_history and spec.obs_history > 1:
            state = state.reshape(spec.obs_history, -1)
        batch = {"observation.state": torch.from_numpy(state)[None]}
        if "observation.environment_state" in self.policy.config.input_features:
            env_state = np.asarray(obs["task_state"], dtype=np.float32)
            if spec.memory:
                if "memory" not in obs:
                    raise ValueError(
                        f"this policy reads a memory of {spec.memory} frames: wrap its env "
                        "with PolicySpec.wrap"
                    )
                env_state = np.concatenate([env_state, np.asarray(obs["memory"], np.float32)])
            if spec.kept:
                if "kept" not in obs:
                    raise ValueError(
                        "this policy reads the task's kept estimate: wrap its env with "
                        "PolicySpec.wrap"
                    )
                env_state = np.concatenate([env_state, np.asarray(obs["kept"], np.float32)])
            batch["observation.environment_state"] = torch.from_numpy(env_state)[None]
        for cam in spec.cameras:
            if cam not in obs.get("images", {}):
                raise ValueError(
                    f"this policy reads camera {cam!r}: make the env with {spec.env_kwargs()}"
                )
            frame = torch.from_numpy(np.ascontiguousarray(obs["images"][cam]))
            batch[camera_feature(cam)] = frame.permute(2, 0, 1)[None].float() / 255.0
        if self.uses_prefix:
            if prefix is None or mask is None:
                raise ValueError("this policy takes the committed prefix and its mask")
            p, m = pad_to_horizon(
                np.asarray(prefix, np.float32), np.asarray(mask, np.float32), spec.model_horizon
            )
            batch[PREFIX_KEY] = torch.from_numpy(p)[None]
            batch[MASK_KEY] = torch.from_numpy(m)[None]
        return batch

    def anchor(self, obs: dict[str, Any]) -> np.ndarray:
        """The pose relative chunks are expressed from (zeros for absolute chunks)."""
        d = self.policy.config.output_features["action"].shape[0]
        if not self.spec.relative_targets:
            return np.zeros(d)
        return np.asarray(obs[self.spec.anchor_key], dtype=np.float64).reshape(-1)[-d:]

    def __call__(self, obs: dict[str, Any], prefix: Any = None, mask: Any = None) -> np.ndarray:
        prefixes = None if prefix is None else np.asarray(prefix)[None]
        masks = None if mask is None else np.asarray(mask)[None]
        return self.chunk_batch([obs], prefixes, masks)[0]

    def reset_row(self, row: int) -> None:
        """A vector env's row starts an episode: its sampling noise restarts from ``seed``, as
        :meth:`reset` restarts a single env's."""
        self._row_generators[row] = self._torch.Generator().manual_seed(self.seed)

    def chunk_batch(
        self,
        observations: list[dict[str, Any]],
        prefixes: Any = None,
        masks: Any = None,
        rows: list[int] | None = None,
    ) -> np.ndarray:
        """The chunks ``(B, t_pred, D)`` of ``B`` observations in one call of the network
        (``prefixes`` ``(B, H, D)`` absolute and ``masks`` ``(B, H)`` for a prefix policy; the
        noise of entry ``b`` drawn from vector row ``rows[b]``'s generator (:meth:`reset_row`),
        without ``rows`` from the single env's (:meth:`reset`)). The network's arithmetic on a
        batch rounds differently in float32's last bits from one observation at a time (about
        1e-7 m)."""
        torch = self._torch
        anchors = [self.anchor(o) for o in observations]
        items = []
        for b, obs in enumerate(observations):
            prefix = None if prefixes is None else np.asarray(prefixes[b], np.float64) - anchors[b]
            items.append(self.batch(obs, prefix, None if masks is None else masks[b]))
        batch = self.pre({k: torch.cat([i[k] for i in items]) for k in items[0]})
        with torch.inference_mode():
            if samples_noise(self.spec.backbone):
                cfg = self.policy.config
                shape = (1, cfg.horizon, cfg.action_feature.shape[0])
                gens = (
                    [self._generator] if rows is None else [self._row_generators[r] for r in rows]
                )
                noise = torch.cat([torch.randn(shape, generator=g) for g in gens])
                chunk = self.policy.predict_action_chunk(batch, noise=noise.to(cfg.device))
            else:
                chunk = self.policy.predict_action_chunk(batch)
            chunk = self.post(chunk)
        return chunk[:, : self.spec.t_pred].double().numpy() + np.stack(anchors)[:, None]


__all__ = ["CheckpointPolicy", "load_checkpoint", "save_checkpoint"]
