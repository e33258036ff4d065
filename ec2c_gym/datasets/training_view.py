"""E2E / E2C / EC2C / C2C training views of a recorded dataset, in the shape LeRobot expects.

:class:`TrainingView` (``root``, ``io`` in :data:`IO_NAMES`, ``obs_history``, ``horizon``,
``step`` frames per model step) is a map-style dataset over a recording
(:mod:`ec2c_gym.datasets.record`): ``view[i]`` and :meth:`TrainingView.batch` (columns loaded
once, :mod:`ec2c_gym.datasets.windows`) give the same values. An item holds
``observation.state``, the I/O's input at frames ``t-(T_obs-1)s .. t`` (oldest first; one
``(T_obs * d,)`` vector with ``flatten_history``), ``action``, its targets at frames
``t + (j+1)s + shift`` (:data:`IO_SOURCES`: row ``j`` is the command reached at the end of model
step ``j``, the chunk executor's grid), the cameras and, with ``environment_state``, the task
state of frame ``t``, and ``*_is_pad`` flags (rows outside the episode repeat its first or last
frame). ``input_features``, ``output_features``, ``delta_timestamps`` and ``stats`` (per key
mean, std floored at ``std_floor``, min, max) configure a LeRobot policy. Bad arguments raise
``ValueError``. The I/O table, the options and a worked example: ``docs/datasets.md``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ec2c_gym.datasets.frames import FrameCache
from ec2c_gym.datasets.parts import FPS, load_episode_metadata
from ec2c_gym.datasets.windows import EpisodeWindows
from ec2c_gym.envs.memory import check_memory, kept_track, memory_offsets
from ec2c_gym.robot.checks import check_int
from ec2c_gym.robot.config import camera_feature, camera_of_feature

IO_NAMES = ("E2E", "E2C", "EC2C", "C2C")
#: What a policy reads beside its I/O's state: the task state (the cameras' stand-in, no
#: camera) or the recording's cameras (no task state): ``ec2c-gym train --obs``.
OBS_INPUTS = ("state", "images")

#: Per I/O: the recorded column of the input history and of the targets, and the targets' frame
#: offset at model step j, ``(j + 1) * step + shift``.
IO_SOURCES: dict[str, tuple[str, str, int]] = {
    "E2E": ("observation.execution", "observation.execution", 0),
    "E2C": ("observation.execution", "action", -1),
    "EC2C": ("observation.state", "action", -1),
    "C2C": ("observation.command", "action", -1),
}

#: Per I/O: the pose relative targets are expressed from, the latest observed pose (frame t)
#: of this column. E2C and EC2C share the anchor E_t, so an EC2C gain cannot come from
#: anchoring on the last command; C2C, which observes no execution, anchors on C_t.
ANCHORS = {
    "E2E": "observation.execution",
    "E2C": "observation.execution",
    "EC2C": "observation.execution",
    "C2C": "observation.command",
}

#: The env's ``obs_mode`` that observes each I/O's input.
OBS_MODES = {"E2E": "E", "E2C": "E", "EC2C": "EC", "C2C": "C"}

STATE, ENV_STATE, ACTION = "observation.state", "observation.environment_state", "action"
#: A camera policy's auxiliary target (``aux_state``): the task state at the current frame,
#: normalised by its statistics; no input feature of any policy (named under
#: ``observation.`` so that LeRobot's processors pass it through to the policy).
AUX_STATE = "observation.aux_task_state"
#: The recorded E and C columns (each a pose and a gripper width per arm).
POSE_KEYS = ("observation.execution", "observation.command")


def _lerobot() -> Any:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    try:
        import torch
        from lerobot.configs.types import FeatureType, PolicyFeature
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError(
            'training views need LeRobot 0.4: pip install "ec2c-gym[lerobot]"'
        ) from exc
    return torch, LeRobotDataset, FeatureType, PolicyFeature


def _moments(x: np.ndarray) -> dict[str, np.ndarray]:
    return {"mean": x.mean(0), "std": x.std(0), "min": x.min(0), "max": x.max(0)}


def _shared_pose(stats: dict[str, Any]) -> dict[str, np.ndarray]:
    """E's and C's statistics pooled (equal counts: one of each a frame), laid out as the EC
    state (E then C): one scale for the one physical quantity whose difference EC2C reads."""
    e, c = ({k: np.asarray(v, np.float64) for k, v in stats[key].items()} for key in POSE_KEYS)
    mean = (e["mean"] + c["mean"]) / 2
    var = (e["std"] ** 2 + c["std"] ** 2) / 2 + ((e["mean"] - c["mean"]) / 2) ** 2
    pooled = {
        "mean": mean,
        "std": np.sqrt(var),
        "min": np.minimum(e["min"], c["min"]),
        "max": np.maximum(e["max"], c["max"]),
    }
    return {k: np.tile(v, 2) for k, v in pooled.items()}


def _stats(raw: dict[str, Any], floor: float, tile: int) -> dict[str, np.ndarray]:
    out = {}
    for name in ("mean", "std", "min", "max"):
        value: np.ndarray = np.asarray(raw[name], dtype=np.float32).reshape(-1)
        if name == "std":
            value = np.maximum(value, np.float32(floor))
        out[name] = np.tile(value, tile)
    return out


class TrainingView:
    """A map-style dataset (``len``, ``[i]``, ``batch``) of one I/O design over a recording.

    Args:
        root: The recorded dataset's folder.
        io: ``"E2E"``, ``"E2C"``, ``"EC2C"`` or ``"C2C"``.
        obs_history: T_obs, model steps of proprioceptive history (>= 1).
        horizon: Model steps predicted (>= 1).
        step: Frames per model step (1: 60 Hz, 3: the paper's 20 Hz).
        cameras: Camera keys to pass through (default: every camera in the dataset).
        environment_state: Also pass ``observation.environment_state`` (current frame).
        window_environment_state: Window the task state over the history like the state.
        memory: Earlier frames of the I/O's state row and the task state appended to
            ``observation.environment_state`` (:mod:`ec2c_gym.envs.memory`; 0: none;
            needs ``environment_state``).
        memory_stride: Frames between them.
        memory_of: ``"all"``: a memory frame holds the state row and the task state;
            ``"task"``: the task state alone.
        flatten_history: ``observation.state`` as one ``(T_obs * d,)`` vector.
        relative_targets: targets (and ``action_previous``) minus the I/O's anchor pose at
            frame t (:data:`ANCHORS`), with statistics of the relative targets.
        row_stats: with ``relative_targets``, the action statistics per row of the chunk,
            shape ``(horizon, D)``: each row is scaled by the spread that row has in the
            demonstrations (the first rows move millimetres, the last ones centimetres), so
            a normalised error costs the near rows, which run first, less.
        episodes: Only these episode indices (LeRobot's ``episodes``).
        std_floor: The smallest std of the normalisation statistics.
        shared_pose_stats: For an I/O that reads both E and C (EC2C), normalise both by
            their pooled statistics (the default), rather than each by its own: a command held
            nearly constant in the demonstrations (the Wipe pad's orientation: std 1e-4 rad) is
            otherwise scaled by the floor, and EC2C, which predicts its commands relative to
            E_t and reads them back, takes a small error in them for many standard
            deviations. An I/O that reads one column keeps that column's statistics.
        video_backend: LeRobot's decoder (``"pyav"``).
        cache_frames: decode the cameras' frames once (:class:`~ec2c_gym.datasets.frames.
            FrameCache`), not per item.
        kept: a bound task (an env's ``unwrapped.scene.task``) whose kept estimate
            (:meth:`~ec2c_gym.tasks.base.Task.keep`, over each episode's recorded task states:
            :func:`~ec2c_gym.envs.memory.kept_track`) follows the task state and the memory in
            ``observation.environment_state``, with statistics of its own; None: none. Needs
            ``environment_state``.
        aux_state: with cameras, also pass :data:`AUX_STATE`: the task state at frame t,
            normalised by its statistics (``aux_stats``), the target of a camera policy's
            auxiliary loss; no input feature.

    Raises:
        ValueError: an unknown I/O, a non-positive size, a camera the dataset lacks, or
            ``aux_state`` without a camera.
    """

    def __init__(
        self,
        root: str | Path,
        io: str,
        obs_history: int = 1,
        horizon: int = 16,
        *,
        step: int = 1,
        cameras: tuple[str, ...] | None = None,
        environment_state: bool = False,
        window_environment_state: bool = False,
        memory: int = 0,
        memory_stride: int = 15,
        memory_of: str = "all",
        flatten_history: bool = False,
        relative_targets: bool = False,
        row_stats: bool = False,
        episodes: list[int] | None = None,
        std_floor: float = 1e-3,
        shared_pose_stats: bool = True,
        video_backend: str = "pyav",
        cache_frames: bool = False,
        aux_state: bool = False,
        kept: Any = None,
    ) -> None:
        if io not in IO_NAMES:
            raise ValueError(f"io must be one of {IO_NAMES}, got {io!r}")
        for name, value in (("obs_history", obs_history), ("horizon", horizon), ("step", step)):
            check_int(name, value, 1, error=ValueError)
        if row_stats and not relative_targets:
            raise ValueError("row_stats needs relative_targets (absolute rows share one range)")
        check_memory(memory, memory_stride, memory_of)
        if (memory or kept is not None) and not environment_state:
            raise ValueError("a memory needs environment_state (it follows the task state)")
        if not (isinstance(std_floor, (int, float)) and std_floor > 0):
            raise ValueError(f"std_floor must be a positive number, got {std_floor!r}")
        torch, LeRobotDataset, FeatureType, PolicyFeature = _lerobot()

        self._torch = torch
        self.io, self.obs_history, self.horizon, self.step = io, obs_history, horizon, step
        self.flatten_history = bool(flatten_history)
        self.environment_state = bool(environment_state or window_environment_state)
        self.window_environment_state = bool(window_environment_state)
        if memory and window_environment_state:
            raise ValueError("memory and window_environment_state both extend the task state")
        self.memory_offsets = memory_offsets(memory, memory_stride)
        self.memory_of = memory_of
        self.relative_targets = bool(relative_targets)
        self.anchor = ANCHORS[io]
        self.state_source, self.target_source, shift = IO_SOURCES[io]
        #: Frame offsets of the input history and of the targets.
        self.past_offsets = [(i - (obs_history - 1)) * step for i in range(obs_history)]
        self.target_offsets = [(j + 1) * step + shift for j in range(horizon)]
        #: The target stream one model step before the first target (``t - 1`` for commands:
        #: the last command sent, the executor's current command; ``t`` for E2E).
        self.previous_target_offset = shift
        src = {self.state_source: self.past_offsets}
        if self.target_source == self.state_source:
            src[self.state_source] = self.past_offsets + self.target_offsets
        else:
            src[self.target_source] = self.target_offsets
        if self.window_environment_state:
            src[ENV_STATE] = self.past_offsets
        self.dataset = LeRobotDataset(
            "ec2c/local",
            root=Path(root),
            episodes=episodes,
            delta_timestamps={k: [o / FPS for o in v] for k, v in src.items()},
            video_backend=video_backend,
        )
        meta = self.dataset.meta
        all_cams = [camera_of_feature(k) for k in meta.camera_keys]
        cameras = tuple(all_cams) if cameras is None else tuple(cameras)
        missing = sorted(set(cameras) - set(all_cams))
        if missing:
            raise ValueError(f"{root} has no camera {missing}; it has {all_cams}")
        self.cameras = cameras
        self.delta_timestamps = {
            STATE: [o / FPS for o in self.past_offsets],
            ACTION: [o / FPS for o in self.target_offsets],
        }

        feats = meta.features
        d = feats[self.state_source]["shape"][0]
        tile = obs_history if self.flatten_history else 1
        self.input_features = {STATE: PolicyFeature(FeatureType.STATE, (d * tile,))}
        stats = meta.stats
        self.shared_pose_stats = bool(shared_pose_stats)
        reads_both = self.state_source == STATE
        state_stats = (
            _shared_pose(stats)
            if self.shared_pose_stats and reads_both
            else stats[self.state_source]
        )
        self.stats = {
            STATE: _stats(state_stats, std_floor, tile),
            ACTION: _stats(stats[self.target_source], std_floor, 1),
        }
        if self.environment_state:
            env_stats = _stats(stats[ENV_STATE], std_floor, 1)
            row = _stats(state_stats, std_floor, 1)
            frame = {
                k: np.concatenate([row[k], env_stats[k]]) if memory_of == "all" else env_stats[k]
                for k in env_stats
            }
            self.stats[ENV_STATE] = {
                k: np.concatenate([env_stats[k], np.tile(frame[k], memory)]) for k in env_stats
            }
            shape = self.stats[ENV_STATE]["mean"].shape
            self.input_features[ENV_STATE] = PolicyFeature(FeatureType.ENV, shape)
        for cam in self.cameras:
            key = camera_feature(cam)
            h, w, c = feats[key]["shape"]
            self.input_features[key] = PolicyFeature(FeatureType.VISUAL, (c, h, w))
            self.stats[key] = {k: np.asarray(v, np.float32) for k, v in stats[key].items()}
        self.output_features = {
            ACTION: PolicyFeature(FeatureType.ACTION, (feats[ACTION]["shape"][0],))
        }
        keys = {self.state_source, self.target_source, self.anchor}
        if self.environment_state:
            keys.add(ENV_STATE)
        self.aux_state = bool(aux_state)
        if self.aux_state:
            if not self.cameras:
                raise ValueError("aux_state is a camera policy's target: the view has no camera")
            keys.add(ENV_STATE)
            self.aux_stats = _stats(stats[ENV_STATE], std_floor, 1)
            self._aux_scale = tuple(
                torch.as_tensor(self.aux_stats[k], dtype=torch.float32) for k in ("mean", "std")
            )
        #: The columns behind :meth:`batch` (:class:`~ec2c_gym.datasets.windows.EpisodeWindows`).
        self.windows = EpisodeWindows(self.dataset, tuple(sorted(keys)))
        #: The cameras' frames decoded once (``cache_frames``), else None: decoded per item.
        self.frame_cache = None
        if cache_frames and self.cameras:
            self.frame_cache = _frame_cache(Path(root), self.dataset, self.windows, self.cameras)
        self._kept = None
        if kept is not None:
            self._kept = self._kept_column(kept, std_floor)
            shape = self.stats[ENV_STATE]["mean"].shape
            self.input_features[ENV_STATE] = PolicyFeature(FeatureType.ENV, shape)
        self.row_stats = bool(row_stats)
        if self.relative_targets:
            self.stats[ACTION] = self._relative_target_stats(std_floor, self.row_stats)

    def _kept_column(self, task: Any, floor: float) -> Any:
        """The kept estimate at every item (``(N, w)`` float32), its statistics appended to the
        task state's."""
        w = self.windows
        track = kept_track(task, w.columns[ENV_STATE].numpy(), (w.position == 0).numpy())
        raw = {"mean": track.mean(0), "std": track.std(0), "min": track.min(0), "max": track.max(0)}
        extra = _stats(raw, floor, 1)
        env = self.stats[ENV_STATE]
        self.stats[ENV_STATE] = {k: np.concatenate([env[k], extra[k]]) for k in env}
        return self._torch.from_numpy(track.astype(np.float32))

    def _relative_target_stats(self, floor: float, per_row: bool) -> dict[str, np.ndarray]:
        """Mean, std, min and max of the relative targets over every window of the view:
        pooled over the rows, or per row (``(horizon, D)``)."""
        torch = self._torch
        chunks, pads = [], []
        for items in torch.split(torch.arange(len(self)), 4096):
            b = self.batch(items)
            chunks.append(b[ACTION])
            pads.append(b["action_is_pad"])
        rel, pad = torch.cat(chunks).double().numpy(), torch.cat(pads).numpy()
        if not per_row:
            return _stats(_moments(rel[~pad]), floor, 1)
        rows = [_stats(_moments(rel[~pad[:, j], j]), floor, 1) for j in range(rel.shape[1])]
        return {k: np.stack([r[k] for r in rows]) for k in rows[0]}

    @property
    def meta(self) -> Any:
        """The underlying ``LeRobotDatasetMetadata``."""
        return self.dataset.meta

    @property
    def episode_of_item(self) -> np.ndarray:
        """The episode index of every item, in item order."""
        return self.windows.episode.numpy()

    def __len__(self) -> int:
        return len(self.dataset)

    def _shape_state(self, state: Any, pad: Any) -> tuple[Any, Any]:
        """(..., T, d) history and (..., T) padding as the view hands them out."""
        if self.flatten_history:
            return state.flatten(start_dim=-2), pad
        if self.obs_history == 1:
            return state[..., 0, :], pad[..., 0]
        return state, pad

    def __getitem__(self, idx: int) -> dict[str, Any]:
        item = self.dataset[idx]
        t = self.obs_history
        out: dict[str, Any] = {}
        state, pad = item[self.state_source], item[f"{self.state_source}_is_pad"]
        if self.target_source == self.state_source:
            out[ACTION], out["action_is_pad"] = state[t:], pad[t:]
            state, pad = state[:t], pad[:t]
        else:
            out[ACTION] = item[self.target_source]
            out["action_is_pad"] = item[f"{self.target_source}_is_pad"]
        out[STATE], out["observation.state_is_pad"] = self._shape_state(state, pad)
        if self.relative_targets:
            anchor = item[self.anchor]
            out[ACTION] = out[ACTION] - (anchor[t - 1] if anchor.ndim == 2 else anchor)
        if self.environment_state:
            out[ENV_STATE] = self._with_memory(item[ENV_STATE][None], self._torch.tensor([idx]))[0]
        for cam in self.cameras:
            out[camera_feature(cam)] = item[camera_feature(cam)]
        for key in ("task", "episode_index", "frame_index", "index", "timestamp"):
            out[key] = item[key]
        return out

    def batch(self, items: Any, *, previous_target: bool = False) -> dict[str, Any]:
        """The items ``items`` stacked into one batch, from columns loaded once.

        Tensor keys equal stacking ``view[i]``: ``observation.state`` (+ ``_is_pad``),
        ``action`` (+ ``action_is_pad``), ``observation.environment_state``, camera frames
        (decoded through LeRobot, item by item) and ``episode_index``. With
        ``previous_target``, also ``action_previous`` ``(B, d)``: the target stream one model
        step before the first target row (what the chunk executor holds as the current command
        when nothing is committed; training builds committed prefixes from it). With
        ``relative_targets`` both are relative to the anchor.
        """
        torch, w = self._torch, self.windows
        items = torch.as_tensor(items, dtype=torch.int64)
        state, pad = w.gather(self.state_source, items, self.past_offsets)
        out: dict[str, Any] = {}
        out[STATE], out["observation.state_is_pad"] = self._shape_state(state, pad)
        out[ACTION], out["action_is_pad"] = w.gather(self.target_source, items, self.target_offsets)
        if self.environment_state:
            env, _ = w.gather(
                ENV_STATE, items, self.past_offsets if self.window_environment_state else [0]
            )
            out[ENV_STATE] = (
                env if self.window_environment_state else self._with_memory(env[:, 0], items)
            )
        if self.aux_state:
            env, _ = w.gather(ENV_STATE, items, [0])
            mean, std = self._aux_scale
            out[AUX_STATE] = (env[:, 0] - mean.to(env.dtype)) / std.to(env.dtype)
        if previous_target:
            prev, _ = w.gather(self.target_source, items, [self.previous_target_offset])
            out["action_previous"] = prev[:, 0]
        if self.relative_targets:
            anchor = w.gather(self.anchor, items, [0])[0]
            out[ACTION] = out[ACTION] - anchor
            if previous_target:
                out["action_previous"] = out["action_previous"] - anchor[:, 0]
        for cam in self.cameras:
            key = camera_feature(cam)
            if self.frame_cache is not None:
                out[key] = self.frame_cache.gather(key, items).float() / 255.0
            else:
                out[key] = torch.stack([self.dataset[int(i)][key] for i in items])
        out["episode_index"] = w.episode[items]
        return out

    def _with_memory(self, env_state: Any, items: Any) -> Any:
        """``(B, n)`` task states followed by the memory frames and the kept estimate of
        ``items``, where the view has them."""
        parts = [env_state]
        if self.memory_offsets:
            frames, _ = self.windows.gather(ENV_STATE, items, self.memory_offsets)
            if self.memory_of == "all":
                rows, _ = self.windows.gather(self.state_source, items, self.memory_offsets)
                frames = self._torch.cat([rows, frames], dim=-1)
            parts.append(frames.flatten(start_dim=1))
        if self._kept is not None:
            parts.append(self._kept[items])
        return parts[0] if len(parts) == 1 else self._torch.cat(parts, dim=-1)

    def __repr__(self) -> str:
        return (
            f"TrainingView({self.io}, obs_history={self.obs_history}, horizon={self.horizon}, "
            f"step={self.step}, frames={len(self)}, cameras={list(self.cameras)})"
        )


def _frame_cache(root: Path, dataset: Any, windows: EpisodeWindows, cameras: tuple) -> Any:
    every = {
        int(m["episode_index"]): int(m.get("camera_every", 1)) for m in load_episode_metadata(root)
    }
    episode, position = windows.episode.numpy(), windows.position.numpy()

    def bar(episodes: list[int]) -> Any:  # on a terminal only (disable=None)
        return tqdm(episodes, desc="decoding frames", unit="ep", leave=False, disable=None)

    return FrameCache(dataset, episode, position, cameras, every, progress=bar)


def training_view(root: str | Path, io: str, obs_history: int = 1, horizon: int = 16, **kwargs):
    """Shorthand for :class:`TrainingView`."""
    return TrainingView(root, io, obs_history, horizon, **kwargs)


__all__ = [
    "ANCHORS",
    "AUX_STATE",
    "IO_NAMES",
    "IO_SOURCES",
    "OBS_INPUTS",
    "OBS_MODES",
    "TrainingView",
    "training_view",
]
