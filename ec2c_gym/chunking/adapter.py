"""LeRobot policies as chunk policies: the observation batched, the chunk returned as commands."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from ec2c_gym.robot.config import camera_feature

#: A chunk policy: ``policy(obs, **prefix) -> (horizon, D)`` commands.
ChunkPolicy = Callable[..., Any]


class LeRobotPolicyAdapter:
    """A LeRobot policy (``predict_action_chunk(batch)``) as a chunk policy.

    The observation becomes a batch of one: ``"observation.state"`` ``(1, S)`` from
    ``obs["state"]``, ``"observation.environment_state"`` ``(1, N)`` from ``obs["task_state"]``
    (if present), ``"observation.images.<camera>"`` ``(1, 3, h, w)`` float in ``[0, 1]`` from
    ``obs["images"]`` (if present) and ``"task"`` ``[task]`` when ``task`` is given. In
    ``"inpaint"`` mode the batch also carries the committed prefix under the keys the
    inpainting policies of :mod:`ec2c_gym.policies` read, ``"observation.command_prefix"``
    ``(1, H, D)`` and ``"observation.command_prefix_mask"`` ``(1, H)`` (a policy trained
    without them ignores them and then behaves as naive async). Values are float32 torch
    tensors on ``device`` (default: the device of the policy's first parameter, else CPU), or
    numpy arrays if torch is not installed. torch is imported at the first call, never at
    module import.

    ``preprocess(batch) -> batch`` and ``postprocess(action) -> action`` (e.g. LeRobot's
    normalisation processors) wrap the call when given. The returned chunk ``(1, H, D)`` or
    ``(H, D)`` (tensor or array) becomes a float64 ``(H, D)`` array; its length must equal the
    runner's ``horizon`` (the executor rejects other shapes). ``reset(env, obs, info)`` calls
    the policy's ``reset()`` if it has one. Inference runs under ``torch.inference_mode()``.
    """

    def __init__(
        self,
        policy: Any,
        *,
        task: str | None = None,
        device: Any = None,
        preprocess: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
        postprocess: Callable[[Any], Any] | None = None,
    ) -> None:
        if not callable(getattr(policy, "predict_action_chunk", None)):
            raise TypeError("policy has no predict_action_chunk(batch) method")
        self.policy = policy
        self.task = task
        self.device = device
        self.preprocess = preprocess
        self.postprocess = postprocess
        self._torch: Any = None
        self._torch_checked = False

    def reset(self, env: Any = None, obs: Any = None, info: Any = None) -> None:
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()

    def _torch_module(self) -> Any:
        if not self._torch_checked:
            self._torch_checked = True
            try:
                self._torch = importlib.import_module("torch")
            except ImportError:
                self._torch = None
        return self._torch

    def _device(self, torch: Any) -> Any:
        if self.device is not None:
            return self.device
        params = getattr(self.policy, "parameters", None)
        if callable(params):
            try:
                return next(iter(params())).device
            except (StopIteration, AttributeError, TypeError):
                pass
        return torch.device("cpu")

    def make_batch(
        self,
        obs: dict[str, Any],
        prefix: np.ndarray | None = None,
        mask: np.ndarray | None = None,
    ) -> dict[str, Any]:
        """The batch handed to ``predict_action_chunk`` (before ``preprocess``)."""
        arrays: dict[str, np.ndarray] = {
            "observation.state": np.asarray(obs["state"], dtype=np.float32)[None]
        }
        if "task_state" in obs:
            arrays["observation.environment_state"] = np.asarray(
                obs["task_state"], dtype=np.float32
            )[None]
        for cam, img in obs.get("images", {}).items():
            chw = np.asarray(img, dtype=np.float32).transpose(2, 0, 1) / 255.0
            arrays[camera_feature(cam)] = chw[None]
        if prefix is not None and mask is not None:
            arrays["observation.command_prefix"] = np.asarray(prefix, dtype=np.float32)[None]
            arrays["observation.command_prefix_mask"] = np.asarray(mask, dtype=np.float32)[None]
        torch = self._torch_module()
        batch: dict[str, Any]
        if torch is None:
            batch = dict(arrays)
        else:
            dev = self._device(torch)
            batch = {
                k: torch.from_numpy(np.ascontiguousarray(v)).to(dev) for k, v in arrays.items()
            }
        if self.task is not None:
            batch["task"] = [self.task]
        return batch

    def __call__(
        self,
        obs: dict[str, Any],
        prefix: np.ndarray | None = None,
        mask: np.ndarray | None = None,
    ) -> np.ndarray:
        batch = self.make_batch(obs, prefix, mask)
        if self.preprocess is not None:
            batch = self.preprocess(batch)
        torch = self._torch_module()
        if torch is None:
            out = self.policy.predict_action_chunk(batch)
        else:
            with torch.inference_mode():
                out = self.policy.predict_action_chunk(batch)
        if self.postprocess is not None:
            out = self.postprocess(out)
        if hasattr(out, "detach"):
            out = out.detach().float().cpu().numpy()
        chunk = np.asarray(out, dtype=np.float64)
        if chunk.ndim == 3 and chunk.shape[0] == 1:
            chunk = chunk[0]
        return chunk


def as_chunk_policy(policy: Any) -> ChunkPolicy:
    """``policy`` itself if it is a plain callable; LeRobot policies (with
    ``predict_action_chunk``) wrapped in :class:`LeRobotPolicyAdapter`, with a warning: the
    bare policy gets unnormalised inputs and returns normalised chunks."""
    if isinstance(policy, LeRobotPolicyAdapter):
        return policy
    if callable(getattr(policy, "predict_action_chunk", None)):
        warnings.warn(
            f"{type(policy).__name__} is wrapped without normalisation: pass "
            "LeRobotPolicyAdapter(policy, preprocess=..., postprocess=...) with its processors, "
            "or load an ec2c-gym checkpoint with ec2c_gym.policies.CheckpointPolicy",
            stacklevel=3,
        )
        return LeRobotPolicyAdapter(policy)
    if callable(policy):
        return policy
    raise TypeError(
        "policy must be a callable policy(obs, prefix=None, mask=None) -> chunk (H, D) or a "
        f"LeRobot policy with predict_action_chunk(batch); got {type(policy).__name__}"
    )
