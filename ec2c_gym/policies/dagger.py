"""``ec2c-gym dagger``: DAgger (Ross et al., 2011) of a training run with the observation-only
expert, through the run's own chunked protocol; ``docs/policies.md`` ("DAgger").

:func:`dagger` writes ``out``: ``out/data``, the aggregate (the run's demonstrations as the first
part, then one part an episode, in the recorder's crash-safe store, merged after every round);
per round ``i`` (1 .. ``rounds``), ``episodes`` rollouts of round ``i - 1``'s policy (round 0:
the run) mixed by chunk with the expert at ``beta_i = beta ** i`` (:func:`beta_at`, imitation's
``ExponentialBetaSchedule``) and labelled by it (:mod:`.dagger_episode`), every failure kept,
then the run's backbone and settings retrained on the aggregate into ``out/rounds/round-<i>``
and copied to ``out/pretrained_model`` (a run ``ec2c-gym eval`` takes); ``out/dagger.json`` and
``out/dagger.md`` (:mod:`.dagger_table`). Rollout seeds count up from ``seed_start`` (default:
above the demonstrations'), none a demonstration's, all below :data:`EVAL_SEED_START`.
``resume`` continues a killed run (or a finished one with more ``rounds``), losing at most the
episode in progress. Bad input raises
:class:`DaggerError` (one line) before anything is written.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Generator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ec2c_gym.cluster import ClusterError, check, connect, in_blocks
from ec2c_gym.datasets.parts import (
    EPISODES_SIDECAR,
    PartWriter,
    RecordError,
    check_first_part,
    load_episode_metadata,
    progress_bar,
    remove,
    sidecar_of,
    write_kept,
)
from ec2c_gym.datasets.store import DATASET_DIRS, Store, write_json_atomic
from ec2c_gym.policies.dagger_episode import dagger_block, local_episodes
from ec2c_gym.policies.dagger_plan import (
    DEFAULT_BETA,
    DEFAULT_EPISODES,
    DEFAULT_ROUNDS,
    LATENCY_S,
    STATE_FILE,
    DaggerError,
    Plan,
    beta_at,
    check_out,
    dagger_error,
    fixed_settings,
    plan,
)
from ec2c_gym.policies.dagger_table import markdown, round_record

#: Episodes a Ray task.
RAY_BLOCK = 2
TABLE_FILE = "dagger.md"
#: What ``out`` holds of the latest round's training run, as a run of its own.
RUN_FILES = ("train_settings.json", "split.json", "loss.csv")


@dataclass
class DaggerResult:
    """What :func:`dagger` produced: ``out``, one record a round, the table's text."""

    out: Path
    rounds: list[dict[str, Any]]
    markdown: str


def dagger(
    policy: str | Path,
    out: str | Path,
    *,
    rounds: int = DEFAULT_ROUNDS,
    episodes: int = DEFAULT_EPISODES,
    beta: float = DEFAULT_BETA,
    steps: int | None = None,
    seed_start: int | None = None,
    mode: str | None = None,
    latency: float = LATENCY_S,
    resume: bool = False,
    ray: str | None = None,
    progress: bool = True,
    device: str = "auto",
) -> DaggerResult:
    """Runs DAgger from the training run ``policy`` into ``out`` (see the module docstring).

    ``mode``: the executor's (default: ``inpaint`` for a policy trained with the committed
    prefix, else ``sync``; temporal ensembling mixes every chunk into every tick and is
    refused); ``latency`` in seconds; ``ray``: roll out on Ray (``"local"`` or an address;
    the workers read the checkpoints, so on a cluster ``out`` must be shared storage);
    ``device``: where the learner rolls out and retrains
    (:data:`~ec2c_gym.torch_device.TORCH_DEVICES`).

    Raises:
        DaggerError: bad input, before anything is written.
    """
    import torch

    p = plan(
        policy,
        rounds=rounds,
        episodes=episodes,
        beta=beta,
        steps=steps,
        seed_start=seed_start,
        mode=mode,
        latency=latency,
        device=device,
    )
    if ray is not None:
        try:
            check(ray)
        except ClusterError as exc:
            raise dagger_error(str(exc)) from None
    out = Path(out)
    state = check_out(out, p.settings, resume)
    torch.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / STATE_FILE, state)
    try:
        _rounds(p, out, state, ray, progress)
    except RecordError as exc:
        raise dagger_error(str(exc)) from None
    return DaggerResult(out, state["rounds"], markdown(state))


def _rounds(p: Plan, out: Path, state: dict[str, Any], ray: str | None, progress: bool) -> None:
    """The rounds the state does not hold, each recorded in it once finished."""
    data = out / "data"
    store = Store(data, {"source": "dagger", **fixed_settings(p.settings)}, resume=data.exists())
    try:
        for r in range(len(state["rounds"]) + 1, p.settings["rounds"] + 1):
            t = time.perf_counter()
            _collect(store, p, out, r, ray, progress)
            rollout_s = time.perf_counter() - t
            training = _retrain(p, out, r, state, progress)
            train_s = time.perf_counter() - t - rollout_s
            _publish(out / "rounds" / f"round-{r}", out)
            meta = [m for m in load_episode_metadata(data) if m.get("dagger", {}).get("round") == r]
            beta = beta_at(p.settings["beta"], r)
            state["rounds"].append(round_record(r, beta, meta, training, rollout_s, train_s))
            write_json_atomic(out / STATE_FILE, state)
            (out / TABLE_FILE).write_text(markdown(state))
    finally:
        store.close()


def _checkpoint(p: Plan, out: Path, r: int) -> Path:
    """The policy that rolls round ``r`` out: the run's, then the previous round's."""
    run = p.run if r == 1 else out / "rounds" / f"round-{r - 1}"
    return run / "pretrained_model"


def _collect(store: Store, p: Plan, out: Path, r: int, ray: str | None, progress: bool) -> None:
    """Round ``r``'s episodes into the store (resumed where it stopped), then the merge."""
    n = p.settings["episodes"]
    target = p.n_demos + r * n
    env_id = p.spec.env_id
    try:
        store.check(target, lambda root, k: check_first_part(root, p.writer_spec, k, env_id))
    except RecordError as exc:
        raise dagger_error(str(exc)) from None
    store.recover()
    if store.phase == "complete" and store.done >= target:
        return
    if store.phase == "complete":
        store.extend()
    if not store.parts:
        _add_demonstrations(store, p)
    first = store.next_seed(p.settings["seed_start"])
    seeds = list(range(first, first + target - store.done))
    checkpoint = _checkpoint(p, out, r)
    setting = {**p.settings, "round": r, "beta": beta_at(p.settings["beta"], r)}
    setting["policy"], setting["device"] = str(checkpoint), p.device
    found = (
        _ray_episodes(ray, checkpoint, setting, seeds)
        if ray is not None
        else local_episodes(checkpoint, setting, seeds)
    )
    bar = progress_bar(f"dagger round {r}", target, store.done) if progress else None
    try:
        write_kept(
            found,
            keep_failures=True,
            new_part=lambda: PartWriter(store.part_path(), p.writer_spec),
            close_part=store.finish_part,
            wanted=len(seeds),
            part_size=1,
            bar=bar,
        )
    finally:
        found.close()
        if bar is not None:
            bar.close()
    store.merge(p.writer_spec["repo_id"])


def _add_demonstrations(store: Store, p: Plan) -> None:
    """The run's demonstrations, copied, as the aggregate's first part (an unlisted copy is
    deleted by the store's recovery)."""
    root = store.part_path()
    remove(root)
    remove(sidecar_of(root))
    root.mkdir(parents=True)
    for sub in DATASET_DIRS:
        if (p.demos / sub).exists():
            shutil.copytree(p.demos / sub, root / sub)
    (root / EPISODES_SIDECAR).replace(sidecar_of(root))
    store.add_part(root, p.n_demos, p.settings["seed_start"])


def _ray_episodes(
    address: str, checkpoint: Path, setting: dict[str, Any], seeds: list[int]
) -> Generator[tuple[int, dict[str, Any]], None, None]:
    """The episodes of ``seeds`` as Ray tasks of :data:`RAY_BLOCK` seeds, in seed order."""
    try:
        ray = connect(address)
    except ClusterError as exc:
        raise dagger_error(str(exc)) from None
    for block in in_blocks(ray, dagger_block, seeds, RAY_BLOCK, str(checkpoint), setting):
        yield from block


def _retrain(p: Plan, out: Path, r: int, state: dict[str, Any], progress: bool) -> dict[str, Any]:
    """The run's backbone and settings trained on the aggregate (resumed if it was killed,
    not again once it finished: its summary is kept in the state)."""
    from ec2c_gym.policies.train import TrainError, train

    if state.get("trained", {}).get("round") == r:
        return state["trained"]
    ts, spec = p.train_settings, p.spec
    # The run's own validation episodes (demonstrations, the aggregate's first part): the
    # rollouts all train, and each round stops early on what the run stopped on.
    split = json.loads((p.run / "split.json").read_text())["validation_episodes"]
    try:
        result = train(
            (out / "data").absolute(),
            spec.io,
            out / "rounds" / f"round-{r}",
            policy=spec.backbone,
            obs_history=spec.obs_history,
            step=spec.step,
            inpaint=spec.inpaint_k_max > 0,
            relative_targets=spec.relative_targets,
            row_stats=bool(ts.get("row_stats", False)),
            shared_pose_stats=bool(ts.get("shared_pose_stats", True)),
            steps=p.settings["steps"] or ts.get("steps"),
            seed=int(ts.get("seed", 0)),
            batch_size=int(ts.get("batch_size", 64)),
            val_fraction=float(ts.get("val_fraction", 0.1)),
            eval_every=ts.get("eval_every"),
            patience=int(ts.get("patience", 4)),
            threads=1,
            resume=True,
            progress=progress,
            obs="images" if spec.cameras else "state",
            vision_backbone=ts.get("vision_backbone") or "conv",
            memory=spec.memory,
            memory_stride=spec.memory_stride,
            memory_of=spec.memory_of,
            kept=spec.kept,
            device=p.device,
            val_episodes=split,
        )
    except TrainError as exc:
        raise dagger_error(f"round {r}'s training: {exc}") from None
    state["trained"] = {
        "round": r,
        "steps": result.steps,
        "best_step": result.best_step,
        "best_val_loss": result.best_val_loss,
        "stopped_early": result.stopped_early,
    }
    write_json_atomic(out / STATE_FILE, state)
    return state["trained"]


def _publish(run: Path, out: Path) -> None:
    """``run``'s policy and settings copied into ``out`` (a crash leaves the old or the new)."""
    tmp, old = out / "pretrained_model.tmp", out / "pretrained_model.old"
    for path in (tmp, old):
        remove(path)
    shutil.copytree(run / "pretrained_model", tmp)
    if (out / "pretrained_model").exists():
        (out / "pretrained_model").rename(old)
    tmp.rename(out / "pretrained_model")
    remove(old)
    for name in RUN_FILES:
        if (run / name).is_file():
            shutil.copyfile(run / name, out / name)


__all__ = [
    "DEFAULT_BETA",
    "DEFAULT_EPISODES",
    "DEFAULT_ROUNDS",
    "LATENCY_S",
    "DaggerError",
    "DaggerResult",
    "Plan",
    "beta_at",
    "dagger",
    "plan",
]
