"""E2E / E2C / EC2C training views of a recorded dataset, in the shape LeRobot policies expect.

A recording (:mod:`ec2c_gym.datasets.record`) stores both streams, so one dataset serves the
three I/O designs of the paper. :class:`TrainingView` wraps ``LeRobotDataset`` and hands a
policy the two keys LeRobot's policies read, ``observation.state`` (input) and ``action``
(target), filled according to the I/O choice, with history ``obs_history`` and prediction
``horizon`` counted in model steps of ``step`` frames (60 fps frames; ``step=3`` is the paper's
20 Hz model rate):

=====  ==============================================  ===========================================
I/O    ``observation.state`` (T_obs = obs_history)     ``action`` (horizon rows)
=====  ==============================================  ===========================================
E2E    execution E at t-(T_obs-1)s .. t                future execution E at t+s .. t+H s
E2C    execution E at t-(T_obs-1)s .. t                commands C sent at t .. t+(H-1)s
EC2C   [E, C] at t-(T_obs-1)s .. t (command history)   commands C sent at t .. t+(H-1)s
=====  ==============================================  ===========================================

(s = ``step``, H = ``horizon``; the command C_t in the EC2C input is the last command sent
before frame t, the one sent at t is the first target row.) Only EC2C sees the command history.
Camera frames (``observation.images.<cam>``, current frame only) and, with
``environment_state=True``, the task-state vector (``observation.environment_state``) are passed
through. Rows outside the episode repeat its first or last frame and are flagged in
``observation.state_is_pad`` / ``action_is_pad`` (LeRobot's padding).

The view also gives what a policy config needs: ``input_features`` / ``output_features``
(LeRobot ``PolicyFeature`` objects), ``delta_timestamps`` (of the view's keys, for a config's
``n_obs_steps``/``horizon``; the view has already applied them), and ``stats`` (normalisation
statistics of the view's keys, from the dataset's own statistics).

Worked example (record, then build a diffusion policy's data for EC2C at the paper's 20 Hz with
a 9-step history and a 30-step horizon)::

    ec2c-gym record --env EC2C-ConveyorSort-v1 --episodes 200 --out data/conveyor --workers 2

    import torch
    from ec2c_gym.datasets.views import TrainingView

    view = TrainingView("data/conveyor", "EC2C", obs_history=9, horizon=30, step=3,
                        environment_state=True)
    item = view[0]
    item["observation.state"].shape   # (9, 14): [E, C] at t-24, t-21, ..., t (frames)
    item["action"].shape              # (30, 7): commands sent at t, t+3, ..., t+87
    view.input_features    # observation.state: STATE (14,), observation.environment_state: ENV
    view.output_features              # {"action": ACTION (7,)}
    loader = torch.utils.data.DataLoader(view, batch_size=64, shuffle=True)

    # the same data as E2C (inputs lose the command history) and E2E (targets are future E):
    e2c = TrainingView("data/conveyor", "E2C", obs_history=9, horizon=30, step=3)
    e2c[0]["observation.state"].shape   # (9, 7): E only
    e2e = TrainingView("data/conveyor", "E2E", obs_history=9, horizon=30, step=3)
    e2e[0]["action"].shape              # (30, 7): E at t+3, ..., t+90

With a LeRobot policy, pass ``view.input_features`` / ``view.output_features`` to its config
(e.g. ``DiffusionConfig(input_features=..., output_features=..., n_obs_steps=9, horizon=30)``)
and ``view.stats`` as its dataset statistics.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

IO_NAMES = ("E2E", "E2C", "EC2C")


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
    torch.set_num_threads(1)
    return torch, LeRobotDataset, FeatureType, PolicyFeature


class TrainingView:
    """A map-style dataset (``len``, ``[i]``) of one I/O design over a recorded dataset.

    Args:
        root: The recorded dataset's folder.
        io: ``"E2E"``, ``"E2C"`` or ``"EC2C"``.
        obs_history: T_obs, model steps of proprioceptive history (>= 1).
        horizon: Model steps predicted (>= 1).
        step: Frames per model step (1: 60 Hz, 3: the paper's 20 Hz).
        cameras: Camera keys to pass through (default: every camera in the dataset).
        environment_state: Also pass ``observation.environment_state``.
        episodes: Only these episode indices (LeRobot's ``episodes``).
        video_backend: LeRobot's decoder (``"pyav"``).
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
        episodes: list[int] | None = None,
        video_backend: str = "pyav",
    ) -> None:
        if io not in IO_NAMES:
            raise ValueError(f"io must be one of {IO_NAMES}, got {io!r}")
        for name, value in (("obs_history", obs_history), ("horizon", horizon), ("step", step)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        torch, LeRobotDataset, FeatureType, PolicyFeature = _lerobot()
        self._torch = torch
        self.io, self.obs_history, self.horizon, self.step = io, obs_history, horizon, step
        root = Path(root)
        # The history and the future of the underlying keys, in seconds.
        from ec2c_gym.datasets.record import FPS

        dt = step / FPS
        past = [(i - (obs_history - 1)) * dt for i in range(obs_history)]
        if io == "E2E":
            self._src = {"observation.execution": past + [(i + 1) * dt for i in range(horizon)]}
        else:
            state_key = "observation.state" if io == "EC2C" else "observation.execution"
            self._src = {state_key: past, "action": [i * dt for i in range(horizon)]}
        self.dataset = LeRobotDataset(
            "ec2c/local",
            root=root,
            episodes=episodes,
            delta_timestamps=self._src,
            video_backend=video_backend,
        )
        meta = self.dataset.meta
        all_cams = [k.removeprefix("observation.images.") for k in meta.camera_keys]
        if cameras is None:
            cameras = tuple(all_cams)
        missing = sorted(set(cameras) - set(all_cams))
        if missing:
            raise ValueError(f"{root} has no camera {missing}; it has {all_cams}")
        self.cameras = tuple(cameras)
        self.environment_state = environment_state
        self.delta_timestamps = {"observation.state": past, "action": self._target_times()}

        feats = meta.features
        e_dim = feats["observation.execution"]["shape"][0]
        in_dim = 2 * e_dim if io == "EC2C" else e_dim
        self.input_features = {"observation.state": PolicyFeature(FeatureType.STATE, (in_dim,))}
        if environment_state:
            shape = tuple(feats["observation.environment_state"]["shape"])
            self.input_features["observation.environment_state"] = PolicyFeature(
                FeatureType.ENV, shape
            )
        for cam in self.cameras:
            h, w, c = feats[f"observation.images.{cam}"]["shape"]
            self.input_features[f"observation.images.{cam}"] = PolicyFeature(
                FeatureType.VISUAL, (c, h, w)
            )
        self.output_features = {"action": PolicyFeature(FeatureType.ACTION, (e_dim,))}
        stats = meta.stats or {}
        state_src = "observation.state" if io == "EC2C" else "observation.execution"
        action_src = "observation.execution" if io == "E2E" else "action"
        self.stats = {"observation.state": stats.get(state_src), "action": stats.get(action_src)}
        for key in self.input_features:
            if key != "observation.state":
                self.stats[key] = stats.get(key)

    def _target_times(self) -> list[float]:
        times = self._src.get("action") or self._src["observation.execution"][self.obs_history :]
        return list(times)

    @property
    def meta(self) -> Any:
        """The underlying ``LeRobotDatasetMetadata``."""
        return self.dataset.meta

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, idx: int) -> dict[str, Any]:
        item = self.dataset[idx]
        t = self.obs_history
        out: dict[str, Any] = {}
        if self.io == "E2E":
            e = item["observation.execution"]
            pad = item["observation.execution_is_pad"]
            out["observation.state"], out["action"] = e[:t], e[t:]
            out["observation.state_is_pad"], out["action_is_pad"] = pad[:t], pad[t:]
        else:
            key = "observation.state" if self.io == "EC2C" else "observation.execution"
            out["observation.state"] = item[key]
            out["observation.state_is_pad"] = item[f"{key}_is_pad"]
            out["action"] = item["action"]
            out["action_is_pad"] = item["action_is_pad"]
        if t == 1:
            out["observation.state"] = out["observation.state"][0]
            out["observation.state_is_pad"] = out["observation.state_is_pad"][0]
        if self.environment_state:
            out["observation.environment_state"] = item["observation.environment_state"]
        for cam in self.cameras:
            out[f"observation.images.{cam}"] = item[f"observation.images.{cam}"]
        for key in ("task", "episode_index", "frame_index", "index", "timestamp"):
            out[key] = item[key]
        return out

    def __repr__(self) -> str:
        return (
            f"TrainingView({self.io}, obs_history={self.obs_history}, horizon={self.horizon}, "
            f"step={self.step}, frames={len(self)}, cameras={list(self.cameras)})"
        )


def training_view(root: str | Path, io: str, obs_history: int = 1, horizon: int = 16, **kwargs):
    """Shorthand for :class:`TrainingView`."""
    return TrainingView(root, io, obs_history, horizon, **kwargs)


__all__ = ["IO_NAMES", "TrainingView", "training_view"]
