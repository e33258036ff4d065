"""Training a chunk policy on a recording: ``ec2c-gym train``.

:func:`train` trains one backbone (:mod:`ec2c_gym.policies.backbones`) for one I/O on one
recording, on ``device`` (the CPU with ``threads`` threads, or a GPU): a :class:`TrainResult`.
The episodes are split by a seeded permutation (``val_fraction``, at least one validation
episode; none on both sides); batches of ``batch_size`` windows are drawn uniformly from the
training windows (with ``inpaint``, each with a committed prefix of its own target commands,
:mod:`.prefix`), normalised with the view's statistics and minimised with the config's
optimizer. Every ``eval_every`` steps (default per backbone, :data:`DEFAULT_EVAL_EVERY`, else
250) the validation loss (fixed windows and noise) is measured, the last state checkpointed and
the best model kept as ``<out>/pretrained_model``; ``patience`` evaluations without improvement
stop it. ``<out>`` also holds ``loss.csv``, ``loss.png``, TensorBoard's ``tensorboard/``,
``split.json`` and ``train_settings.json``. ``resume=True`` continues from the last checkpoint
to the model an uninterrupted run gives. Bad arguments, a folder that is not a recording or an
existing ``out`` without ``resume`` raise :class:`TrainError`. Details: ``docs/policies.md``.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

from ec2c_gym.datasets.record import load_episode_metadata
from ec2c_gym.datasets.training_view import IO_NAMES, OBS_INPUTS, TrainingView
from ec2c_gym.envs.memory import check_memory, kept_task
from ec2c_gym.policies.backbones import (
    BACKBONES,
    INPAINT_K_MAX,
    T_PRED,
    build_config,
    flattens_history,
    model_horizon,
    policy_class,
)
from ec2c_gym.policies.checkpoint import save_checkpoint
from ec2c_gym.policies.prefix import MASK_KEY, PREFIX_KEY, training_prefix
from ec2c_gym.policies.spec import PolicySpec
from ec2c_gym.policies.vision import VISION_BACKBONES
from ec2c_gym.robot.checks import check_int
from ec2c_gym.robot.config import camera_of_feature
from ec2c_gym.torch_device import resolve_device

#: Default training steps per backbone (CPU-sized; ``benchmarks/bench_policy.py`` times them). The
#: flow's 16,000: at 4,000 its validation loss was still falling and its Toss policy landed
#: 5/30, at 16,000 26/30 (200 demonstrations, EC2C with inpainting; docs/policies.md).
DEFAULT_STEPS = {"mlp": 4000, "act": 3000, "diffusion": 3000, "flow": 16000}
#: Default validation period per backbone (steps; ``patience`` periods without improvement stop
#: a run): the flow's loss, a noisier estimate than a regressor's, needs the longer period.
DEFAULT_EVAL_EVERY = {"flow": 1000}
VAL_WINDOWS = 2048


class TrainError(ValueError):
    """A training run cannot start: bad arguments or an unusable dataset or output folder."""


@dataclass
class TrainResult:
    """What :func:`train` produced."""

    out: Path
    steps: int
    best_step: int
    best_val_loss: float
    train_loss: float
    seconds: float
    stopped_early: bool


def _check(backbone: str, io: str, obs_history: int, steps: int, batch_size: int) -> None:

    if backbone not in BACKBONES:
        raise TrainError(f"policy must be one of {', '.join(BACKBONES)}, got {backbone!r}")
    if io not in IO_NAMES:
        raise TrainError(f"io must be one of {', '.join(IO_NAMES)}, got {io!r}")
    for name, value in (("obs_history", obs_history), ("steps", steps), ("batch", batch_size)):
        check_int(name, value, 1, error=TrainError)


def recording(dataset: str | Path) -> tuple[str, tuple[int, ...]]:
    """The env id and the episode seeds of the recording at ``dataset`` (TrainError if it is
    none, or its episodes do not name one env)."""
    dataset = Path(dataset)

    if not (dataset / "meta" / "info.json").is_file():
        raise TrainError(f"{dataset} is not a recorded dataset (no meta/info.json)")
    meta = load_episode_metadata(dataset)
    env_ids = {m.get("env_id") for m in meta}
    if len(env_ids) != 1 or None in env_ids:
        raise TrainError(
            f"{dataset}: its episodes do not name one env id ({sorted(map(str, env_ids))})"
        )
    env_id = env_ids.pop()
    assert env_id is not None  # checked above
    return env_id, tuple(int(m["seed"]) for m in meta)


def spec_view(spec: PolicySpec, dataset: str | Path, settings: dict[str, Any]) -> TrainingView:
    """The training view of a run (``spec`` and its ``train_settings.json``) on ``dataset``,
    every frame, the cameras' frames decoded once."""
    return TrainingView(
        dataset,
        spec.io,
        spec.obs_history,
        spec.model_horizon,
        step=spec.step,
        cameras=spec.cameras,
        environment_state=not spec.cameras,
        memory=spec.memory,
        memory_stride=spec.memory_stride,
        memory_of=spec.memory_of,
        flatten_history=spec.flatten_history,
        relative_targets=spec.relative_targets,
        row_stats=settings["row_stats"],
        shared_pose_stats=settings["shared_pose_stats"],
        cache_frames=True,
        aux_state=bool(settings.get("aux_state", 0.0)),
        kept=kept_task(spec.env_id) if spec.kept else None,
    )


def trainable_items(view: Any, meta: list[dict[str, Any]]) -> np.ndarray:
    """Per item of ``view``, whether a training window may start there: every frame, except in
    an episode whose sidecar names its ``dagger.train_frames`` (a DAgger rollout's: the frames
    whose labels are the plan the state follows, :func:`~ec2c_gym.policies.dagger_episode.
    train_frames`)."""
    episode = view.episode_of_item
    ok = np.ones(len(episode), dtype=bool)
    for m in meta:
        named = (m.get("dagger") or {}).get("train_frames")
        if named is None:
            continue
        items = np.flatnonzero(episode == m["episode_index"])
        frames = np.asarray(named, dtype=np.int64)
        ok[items] = False
        ok[items[frames[frames < len(items)]]] = True
    return ok


class _Run:
    """The state of one training run, checkpointed as a whole."""

    def __init__(
        self,
        spec: PolicySpec,
        view: Any,
        seed: int,
        val_fraction: float,
        patience: int,
        vision_backbone: str = "conv",
        device: str = "cpu",
        aux_state: float = 0.0,
        val_episodes: list[int] | None = None,
    ) -> None:
        import torch
        from lerobot.policies.factory import make_pre_post_processors

        self.torch, self.spec, self.view = torch, spec, view
        torch.manual_seed(seed)
        self.generator = torch.Generator().manual_seed(seed)
        episodes = np.unique(view.episode_of_item)
        order = np.random.default_rng(seed).permutation(episodes)
        n_val = max(1, round(val_fraction * len(episodes))) if len(episodes) > 1 else 0
        val_eps = order[:n_val] if val_episodes is None else np.asarray(val_episodes)
        in_val = np.isin(view.episode_of_item, val_eps)
        trainable = trainable_items(view, load_episode_metadata(Path(view.dataset.root)))
        self.train_items = torch.from_numpy(np.flatnonzero(~in_val & trainable))
        val_items = np.flatnonzero(in_val) if len(val_eps) else np.flatnonzero(~in_val)
        pick = np.random.default_rng(seed + 1).permutation(len(val_items))[:VAL_WINDOWS]
        self.val_items = torch.from_numpy(np.sort(val_items[pick]))
        self.val_episodes = [int(e) for e in val_eps]
        self.config = build_config(
            spec.backbone,
            view,
            spec.obs_history,
            spec.inpaint_k_max,
            vision_backbone,
            device,
            aux_state,
        )
        stats = dict(view.stats)
        if spec.inpaint_k_max > 0:
            stats[PREFIX_KEY] = stats["action"]
        self.policy = policy_class(self.config)(self.config).to(device)
        if view.frame_cache is not None:
            view.frame_cache.to(device)  # stays on the CPU if it does not fit
        self.pre, self.post = make_pre_post_processors(self.config, dataset_stats=stats)
        self.optimizer = self.config.get_optimizer_preset().build(self.policy.get_optim_params())
        self.scheduler = None
        self.history: list[dict[str, float]] = []
        self.step = 0
        self.best = (float("inf"), 0)
        self.since_best = 0
        self.patience = patience

    def make_scheduler(self, steps: int) -> None:
        preset = self.config.get_scheduler_preset()
        if preset is not None:
            self.scheduler = preset.build(self.optimizer, steps)

    def batch(self, items: Any, generator: Any) -> dict[str, Any]:
        inpaint = self.spec.inpaint_k_max > 0
        raw = self.view.batch(items, previous_target=inpaint)
        if inpaint:
            prefix, mask = training_prefix(
                raw["action"], raw.pop("action_previous"), self.spec.inpaint_k_max, generator
            )
            raw[PREFIX_KEY], raw[MASK_KEY] = prefix, mask
        return self.pre(raw)

    def train_step(self, batch_size: int) -> float:
        torch = self.torch
        pick = torch.randint(len(self.train_items), (batch_size,), generator=self.generator)
        batch = self.batch(self.train_items[pick], self.generator)
        self.policy.train()
        loss, _ = self.policy.forward(batch)
        self.optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.policy.parameters(), 10.0)
        self.optimizer.step()
        if self.scheduler is not None:
            self.scheduler.step()
        self.step += 1
        return float(loss.item())

    def val_loss(self) -> float:
        torch = self.torch
        total, n = 0.0, 0
        with torch.random.fork_rng(), torch.no_grad():
            torch.manual_seed(12345)  # the same noise and prefixes at every evaluation
            gen = torch.Generator().manual_seed(12345)
            self.policy.eval()
            for chunk in torch.split(self.val_items, 256):
                loss, _ = self.policy.forward(self.batch(chunk, gen))
                total += float(loss) * len(chunk)
                n += len(chunk)
        return total / max(n, 1)

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> dict[str, Any]:
        return {
            "step": self.step,
            "optimizer": self.optimizer.state_dict(),
            "scheduler": self.scheduler.state_dict() if self.scheduler is not None else None,
            "generator": self.generator.get_state(),
            "torch_rng": self.torch.get_rng_state(),
            "history": self.history,
            "best": self.best,
            "since_best": self.since_best,
            "model": self.policy.state_dict(),
        }

    def load_state(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        if self.scheduler is not None and state["scheduler"] is not None:
            self.scheduler.load_state_dict(state["scheduler"])
        self.generator.set_state(state["generator"])
        self.torch.set_rng_state(state["torch_rng"])
        self.history, self.best = state["history"], tuple(state["best"])
        self.step, self.since_best = state["step"], state["since_best"]


def _replace_dir(tmp: Path, final: Path) -> None:
    """Moves ``tmp`` to ``final``; a crash leaves either the old or the new folder."""
    old = final.with_name(final.name + ".old")
    if old.exists():
        shutil.rmtree(old)
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    if old.exists():
        shutil.rmtree(old)


def _write_curves(out: Path, history: list[dict[str, float]]) -> None:
    with open(out / "loss.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["step", "train_loss", "val_loss"])
        w.writeheader()
        w.writerows(history)
    matplotlib.use("Agg")  # here, not at import: importing leaves a session's backend alone
    fig, ax = plt.subplots(figsize=(5, 3.2))
    steps = [h["step"] for h in history]
    ax.plot(steps, [h["train_loss"] for h in history], label="train")
    ax.plot(steps, [h["val_loss"] for h in history], label="validation")
    ax.set_xlabel("step")
    ax.set_ylabel("loss (normalised)")
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "loss.png", dpi=100)
    plt.close(fig)


def train(
    dataset: str | Path,
    io: str,
    out: str | Path,
    *,
    policy: str = "mlp",
    obs_history: int = 1,
    step: int = 3,
    inpaint: bool = False,
    relative_targets: bool = True,
    row_stats: bool = False,
    shared_pose_stats: bool = True,
    steps: int | None = None,
    seed: int = 0,
    batch_size: int = 64,
    val_fraction: float = 0.1,
    eval_every: int | None = None,
    patience: int = 4,
    threads: int = 1,
    resume: bool = False,
    progress: bool = True,
    obs: str = "state",
    vision_backbone: str = "conv",
    memory: int = 0,
    memory_stride: int = 15,
    memory_of: str = "all",
    device: str = "auto",
    aux_state: float = 0.0,
    val_episodes: list[int] | None = None,
    kept: bool = False,
) -> TrainResult:
    """Trains ``policy`` for ``io`` on ``dataset``; see the module docstring. ``obs="images"``
    reads the recording's cameras (encoded by ``vision_backbone``,
    :mod:`ec2c_gym.policies.vision`) instead of the task state. ``memory`` earlier frames,
    ``memory_stride`` ticks apart, of the I/O's state and the task state (``memory_of="all"``)
    or of the task state alone (``"task"``) follow the task state (:mod:`ec2c_gym.envs.memory`).
    ``device`` is one of :data:`~ec2c_gym.torch_device.TORCH_DEVICES` (``auto``: CUDA where
    there is a GPU); a checkpoint trained on one device loads on any. ``aux_state`` > 0 (camera
    MLPs): the weight of an auxiliary loss that trains the camera features to predict the task
    state as well (training only; :mod:`ec2c_gym.policies.chunk_mlp`). ``val_episodes``: the
    validation episodes by index (default: a seeded ``val_fraction`` of them). ``kept``: the
    policy also reads the task's kept estimate (a keyframe memory,
    :class:`~ec2c_gym.envs.memory.KeptEstimate`; PlugBlind's holes last seen clear). Windows start
    only at the frames a DAgger rollout's sidecar allows (:func:`trainable_items`).

    Raises:
        TrainError: bad arguments, a folder that is not a recording, an output folder that
            exists without ``resume`` (or holds another run's settings with it).
    """
    import torch

    steps = DEFAULT_STEPS.get(policy, 1) if steps is None else steps
    if eval_every is None:
        eval_every = DEFAULT_EVAL_EVERY.get(policy, 250)
    _check(policy, io, obs_history, steps, batch_size)
    try:
        device = resolve_device(device)
    except ValueError as exc:
        raise TrainError(str(exc)) from None
    if inpaint and policy == "act":
        raise TrainError("inpainting is built into every backbone but ACT")
    dataset, out = Path(dataset), Path(out)
    spec = _spec(dataset, policy, io, obs_history, step, inpaint, relative_targets)
    if obs not in OBS_INPUTS:
        raise TrainError(f"obs must be one of {', '.join(OBS_INPUTS)}, got {obs!r}")
    if vision_backbone not in VISION_BACKBONES:
        raise TrainError(f"vision_backbone must be one of {', '.join(VISION_BACKBONES)}")
    try:
        check_memory(memory, memory_stride, memory_of)
    except ValueError as exc:
        raise TrainError(str(exc)) from None
    if not (isinstance(aux_state, (int, float)) and 0.0 <= aux_state <= 100.0):
        raise TrainError(f"aux_state must be a weight in [0, 100], got {aux_state!r}")
    if aux_state and (obs != "images" or policy != "mlp"):
        raise TrainError("aux_state is a camera MLP's loss: train it with obs='images', mlp")
    # Checked on the recording's metadata, before its frames are read: one seed an episode.
    episodes = set(range(len(spec.train_seeds)))
    if val_episodes is not None and not (val_episodes and set(val_episodes) < episodes):
        raise TrainError(
            f"val_episodes must name episodes of {dataset} and leave one to train on, "
            f"got {val_episodes}"
        )
    if obs == "images":
        if memory or kept:
            raise TrainError("a memory holds the task state: train it with obs='state'")
        spec = replace(spec, **_camera_fields(dataset))
    if memory:
        spec = replace(spec, memory=memory, memory_stride=memory_stride, memory_of=memory_of)
    if kept:
        try:
            kept_task(spec.env_id)
        except ValueError as exc:
            raise TrainError(str(exc)) from None
        spec = replace(spec, kept=True)
    # Only where used, so that a run from before the option resumes with equal settings.
    fields = {k: v for k, v in asdict(spec).items() if k != "kept" or v}
    settings = {
        **fields,
        "train_seeds": None,
        "seed": seed,
        "batch_size": batch_size,
        "steps": steps,
        "val_fraction": val_fraction,
        "eval_every": eval_every,
        "patience": patience,
        "row_stats": bool(row_stats),
        "shared_pose_stats": bool(shared_pose_stats),
        "vision_backbone": vision_backbone if spec.cameras else None,
        # Only where used, so that a run from before the options resumes with equal settings.
        **({"aux_state": float(aux_state)} if aux_state else {}),
        **({"val_episodes": [int(e) for e in val_episodes]} if val_episodes is not None else {}),
    }
    _check_out(out, settings, resume)
    torch.set_num_threads(threads)
    view = spec_view(spec, dataset, settings)
    run = _Run(
        spec, view, seed, val_fraction, patience, vision_backbone, device, aux_state, val_episodes
    )
    run.make_scheduler(steps)
    out.mkdir(parents=True, exist_ok=True)
    (out / "train_settings.json").write_text(json.dumps(settings, indent=1))
    (out / "split.json").write_text(json.dumps({"validation_episodes": run.val_episodes}))
    last = out / "checkpoints" / "last" / "training_state.pt"
    if resume and last.is_file():
        run.load_state(torch.load(last, weights_only=False, map_location=device))
    return _loop(run, out, steps, batch_size, eval_every, progress)


def _camera_fields(dataset: Path) -> dict[str, Any]:
    """The spec's camera fields for a policy that reads every camera of ``dataset``."""
    info = json.loads((dataset / "meta" / "info.json").read_text())
    keys = sorted(k for k, f in info["features"].items() if f["dtype"] == "video")
    if not keys:
        raise TrainError(f"--obs images needs a recording made with --cameras; {dataset} has none")
    h, w, _ = info["features"][keys[0]]["shape"]
    every = {int(m.get("camera_every", 1)) for m in load_episode_metadata(dataset)}
    if len(every) != 1:
        raise TrainError(f"{dataset}: its episodes' cameras ran at different rates {sorted(every)}")
    return {
        "cameras": tuple(camera_of_feature(k) for k in keys),
        "image_size": (int(h), int(w)),
        "camera_every": every.pop(),
    }


def _spec(
    dataset: Path,
    policy: str,
    io: str,
    obs_history: int,
    step: int,
    inpaint: bool,
    relative_targets: bool,
) -> PolicySpec:
    """What the checkpoint will carry (the recording's env and seeds included)."""
    env_id, seeds = recording(dataset)
    return PolicySpec(
        backbone=policy,
        io=io,
        obs_history=obs_history,
        step=step,
        t_pred=T_PRED,
        model_horizon=model_horizon(policy),
        flatten_history=flattens_history(policy),
        inpaint_k_max=INPAINT_K_MAX if inpaint else 0,
        relative_targets=bool(relative_targets),
        env_id=env_id,
        dataset=str(dataset),
        train_seeds=seeds,
    )


def _check_out(out: Path, settings: dict[str, Any], resume: bool) -> None:
    """A new run needs a new folder; a resumed one the same settings."""
    if out.exists() and not resume:
        raise TrainError(f"{out} exists: pass --resume to continue it, or another --out")
    if resume and (out / "train_settings.json").is_file():
        before = json.loads((out / "train_settings.json").read_text())
        settings = json.loads(json.dumps(settings))  # tuples read back as lists
        if before != settings:
            changed = sorted(k for k in settings if before.get(k) != settings[k])
            raise TrainError(f"{out} holds a run with other settings ({', '.join(changed)})")


def _loop(
    run: _Run, out: Path, steps: int, batch_size: int, eval_every: int, progress: bool
) -> TrainResult:
    """Steps until ``steps`` or early stopping, validating and checkpointing on the way; the
    curves also go to TensorBoard (``<out>/tensorboard``; a resumed run drops the events past
    its checkpoint, so they are written once)."""
    from torch.utils.tensorboard import SummaryWriter

    t0, losses, stopped = time.perf_counter(), [], False
    desc = f"train {run.spec.backbone} {run.spec.io}"
    bar = tqdm(total=steps, initial=run.step, desc=desc, disable=not progress)
    board = SummaryWriter(str(out / "tensorboard"), purge_step=run.step or None)
    lap = (time.perf_counter(), run.step)
    while run.step < steps and not stopped:
        losses.append(run.train_step(batch_size))
        bar.update(1)
        if run.step % eval_every == 0 or run.step == steps:
            stopped = _evaluate_and_checkpoint(run, out, float(np.mean(losses)))
            bar.set_postfix(loss=f"{np.mean(losses):.4f}", val=f"{run.history[-1]['val_loss']:.4f}")
            _log_board(board, run, lap)
            lap, losses = (time.perf_counter(), run.step), []
    board.close()
    bar.close()
    _write_curves(out, run.history)
    best_val, best_step = run.best
    return TrainResult(
        out,
        run.step,
        int(best_step),
        float(best_val),
        run.history[-1]["train_loss"] if run.history else float("nan"),
        time.perf_counter() - t0,
        stopped,
    )


def _log_board(board: Any, run: _Run, lap: tuple[float, int]) -> None:
    """The latest validation's losses, the learning rate and the steps/s since ``lap``."""
    last = run.history[-1]
    board.add_scalar("loss/train", last["train_loss"], run.step)
    board.add_scalar("loss/validation", last["val_loss"], run.step)
    board.add_scalar("learning_rate", run.optimizer.param_groups[0]["lr"], run.step)
    seconds = time.perf_counter() - lap[0]
    board.add_scalar("steps_per_s", (run.step - lap[1]) / max(seconds, 1e-9), run.step)
    board.flush()


def _evaluate_and_checkpoint(run: _Run, out: Path, train_loss: float) -> bool:
    """Validation, best model, last checkpoint; returns whether to stop early."""
    val = run.val_loss()
    run.history.append({"step": run.step, "train_loss": train_loss, "val_loss": val})
    if val < run.best[0]:
        run.best, run.since_best = (val, run.step), 0
        tmp = out / "pretrained_model.tmp"
        if tmp.exists():
            shutil.rmtree(tmp)
        save_checkpoint(tmp, run.policy, run.pre, run.post, run.spec)
        _replace_dir(tmp, out / "pretrained_model")
    else:
        run.since_best += 1
    tmp = out / "checkpoints" / "last.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    run.torch.save(run.state(), tmp / "training_state.pt")
    with open(tmp / "training_state.pt", "rb+") as f:
        os.fsync(f.fileno())
    _replace_dir(tmp, out / "checkpoints" / "last")
    _write_curves(out, run.history)
    return run.since_best >= run.patience


__all__ = [
    "DEFAULT_EVAL_EVERY",
    "DEFAULT_STEPS",
    "TrainError",
    "TrainResult",
    "recording",
    "spec_view",
    "train",
    "trainable_items",
]
