"""What a trained checkpoint carries besides its weights: :class:`PolicySpec`.

``ec2c_policy.json`` beside LeRobot's ``config.json`` and processors records how the policy was
trained (I/O, history, model rate, horizon, backbone, the env and the episode seeds it was
trained on), so evaluation builds the env, the observation history and the chunk exactly as
training did and refuses seeds the policy was trained on.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ec2c_gym.datasets.training_view import ANCHORS, OBS_MODES
from ec2c_gym.envs.memory import MEMORY_COLUMNS, KeptEstimate, ObservationMemory

SPEC_FILE = "ec2c_policy.json"


@dataclass(frozen=True)
class PolicySpec:
    """How a checkpoint was trained.

    Attributes:
        backbone: ``"mlp"``, ``"act"``, ``"diffusion"`` or ``"flow"``.
        io: ``"E2E"``, ``"E2C"``, ``"EC2C"`` or ``"C2C"``.
        obs_history: T_obs, model steps of state history.
        step: control ticks per model step (3: 20 Hz at 60 Hz control).
        t_pred: chunk rows the executor runs (the paper's 30).
        model_horizon: rows the model predicts (>= ``t_pred``; 32 for the U-Net).
        flatten_history: the state history is one vector (MLP, ACT).
        inpaint_k_max: committed model steps drawn in training (0: no prefix input).
        relative_targets: chunks are predicted relative to the I/O's anchor pose at the
            current step (``ec2c_gym.datasets.training_view.ANCHORS``) and made absolute here.
        env_id: the env the demonstrations were recorded on.
        dataset: the dataset's folder, as given to training.
        train_seeds: episode seeds of the demonstrations (training and validation).
        cameras: the cameras the policy reads (``--obs images``; empty: the task state).
        image_size: their (height, width), pixels.
        camera_every: control ticks between their frames, as recorded.
        memory: earlier ticks of the I/O's state and the task state the policy reads
            (:mod:`ec2c_gym.envs.memory`; 0: none).
        memory_stride: control ticks between them.
        memory_of: what a frame holds: ``"all"`` (the I/O's state row and the task state) or
            ``"task"`` (the task state alone).
        kept: the policy reads the task's kept estimate after the memory
            (:class:`~ec2c_gym.envs.memory.KeptEstimate`, a keyframe memory).
    """

    backbone: str
    io: str
    obs_history: int
    step: int
    t_pred: int
    model_horizon: int
    flatten_history: bool
    inpaint_k_max: int
    relative_targets: bool
    env_id: str
    dataset: str
    train_seeds: tuple[int, ...] = field(default_factory=tuple)
    cameras: tuple[str, ...] = ()
    image_size: tuple[int, int] = (96, 96)
    camera_every: int = 1
    memory: int = 0
    memory_stride: int = 15
    memory_of: str = "all"
    kept: bool = False

    @property
    def obs_mode(self) -> str:
        return OBS_MODES[self.io]

    @property
    def default_mode(self) -> str:
        """The executor mode it runs in unless told: ``inpaint`` when trained with the
        committed prefix, else ``sync``."""
        return "inpaint" if self.inpaint_k_max > 0 else "sync"

    @property
    def anchor_key(self) -> str:
        """The observation key whose latest pose anchors relative chunks."""
        return ANCHORS[self.io].removeprefix("observation.")

    def env_kwargs(self) -> dict[str, object]:
        """The ``gym.make`` keywords whose observation matches training (with cameras: only
        the policy's, at its size and rate)."""
        kwargs: dict[str, object] = {
            "obs_mode": self.obs_mode,
            "obs_history": self.obs_history,
            "history_stride": self.step,
            "task_state": True,
        }
        if self.cameras:
            kwargs["cameras"] = self.cameras
            kwargs["image_size"] = self.image_size
            kwargs["camera_every"] = self.camera_every
        return kwargs

    def wrap(self, env: Any) -> Any:
        """``env`` with the policy's memory (:class:`~ec2c_gym.envs.memory.ObservationMemory`
        of its I/O's columns) and kept estimate (:class:`~ec2c_gym.envs.memory.KeptEstimate`),
        or ``env`` itself for a policy with neither."""
        if self.memory:
            columns = MEMORY_COLUMNS[self.obs_mode] if self.memory_of == "all" else ()
            env = ObservationMemory(env, self.memory, self.memory_stride, columns)
        return KeptEstimate(env) if self.kept else env

    def save(self, folder: str | Path) -> None:
        data = asdict(self)
        data["train_seeds"] = list(self.train_seeds)
        (Path(folder) / SPEC_FILE).write_text(json.dumps(data, indent=1))

    @classmethod
    def load(cls, folder: str | Path) -> PolicySpec:
        path = Path(folder) / SPEC_FILE
        if not path.is_file():
            raise ValueError(f"{folder} is not an ec2c-gym policy checkpoint (no {SPEC_FILE})")
        data = json.loads(path.read_text())
        data["train_seeds"] = tuple(data["train_seeds"])
        data["cameras"] = tuple(data.get("cameras", ()))
        data["image_size"] = tuple(data.get("image_size", (96, 96)))
        return cls(**data)


def run_spec(run: str | Path, env_id: str | None = None) -> PolicySpec:
    """The spec of a training run's checkpoint (``<run>/pretrained_model``); ``ValueError``
    naming the problem if ``run`` is no training run or was trained on another env than
    ``env_id``."""
    folder = Path(run) / "pretrained_model"
    if not folder.is_dir():
        raise ValueError(f"{run} is not a training run (no pretrained_model)")
    spec = PolicySpec.load(folder)
    if env_id is not None and spec.env_id != env_id:
        raise ValueError(f"{run} was trained on {spec.env_id}, not {env_id}")
    return spec


__all__ = ["SPEC_FILE", "PolicySpec", "run_spec"]
