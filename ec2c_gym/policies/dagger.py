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
import math
import shutil
import time
from collections.abc import Generator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ec2c_gym.chunking.report import EVAL_SEED_START
from ec2c_gym.chunking.runner import MODES
from ec2c_gym.cluster import ClusterError, check, connect, remote
from ec2c_gym.datasets.parts import (
    EPISODES_SIDECAR,
    FPS,
    VCODEC,
    PartWriter,
    RecordError,
    check_first_part,
    load_episode_metadata,
    progress_bar,
    remove,
    sidecar_of,
    write_kept,
)
from ec2c_gym.datasets.record import part_writer_spec
from ec2c_gym.datasets.store import DATASET_DIRS, Store, write_json_atomic
from ec2c_gym.envs.registry import REGISTRY
from ec2c_gym.policies.dagger_episode import dagger_block, local_episodes
from ec2c_gym.policies.dagger_table import markdown, round_record
from ec2c_gym.policies.spec import PolicySpec, run_spec
from ec2c_gym.robot.config import check_int

#: Rounds, episodes a round and the decay of beta by default.
DEFAULT_ROUNDS, DEFAULT_EPISODES, DEFAULT_BETA = 3, 20, 0.5
#: The latency (s) by default: the ceilings' and ``ec2c-gym eval``'s.
LATENCY_S = 0.1
#: Episodes a Ray task.
RAY_BLOCK = 2
STATE_FILE, TABLE_FILE = "dagger.json", "dagger.md"
#: What ``out`` holds of the latest round's training run, as a run of its own.
RUN_FILES = ("train_settings.json", "split.json", "loss.csv")


class DaggerError(ValueError):
    """DAgger cannot run: bad arguments, a run it cannot extend, an unusable ``out``."""


def beta_at(beta: float, round_: int) -> float:
    """The expert's share of round ``round_``: ``beta ** round_`` (round 0: 1)."""
    return float(beta) ** round_


@dataclass
class Plan:
    """A checked request: the run, its spec and settings, the seeds, the recorder's spec."""

    run: Path
    spec: PolicySpec
    train_settings: dict[str, Any]
    settings: dict[str, Any]
    demos: Path
    n_demos: int
    writer_spec: dict[str, Any]

    @property
    def seeds(self) -> range:
        s = self.settings
        return range(s["seed_start"], s["seed_start"] + s["rounds"] * s["episodes"])


def _fail(message: str) -> DaggerError:
    return DaggerError(message.replace("\n", " "))


def _numbers(rounds: Any, episodes: Any, beta: Any, steps: Any, latency: Any) -> None:
    check_int("rounds", rounds, 1, error=DaggerError)
    check_int("episodes", episodes, 1, error=DaggerError)
    if steps is not None:
        check_int("steps", steps, 1, error=DaggerError)
    ok = isinstance(beta, int | float) and not isinstance(beta, bool) and 0 <= beta <= 1
    if not ok:
        raise _fail(f"beta must be a number in [0, 1], got {beta!r}")
    if not (isinstance(latency, int | float) and math.isfinite(latency) and latency >= 0):
        raise _fail(f"latency must be a finite number of seconds >= 0, got {latency!r}")


def _run(policy: Path) -> tuple[PolicySpec, dict[str, Any]]:
    """The run's spec and training settings: an ``ec2c-gym train`` run on a registered id."""
    try:
        spec = run_spec(policy)
    except ValueError as exc:
        raise _fail(str(exc)) from None
    if spec.env_id not in REGISTRY:
        raise _fail(
            f"{policy} was trained on {spec.env_id}, which has no observation-only expert "
            f"(the registered ids: {', '.join(REGISTRY)})"
        )
    if spec.io == "E2E":
        raise _fail(
            f"{policy} is an E2E policy: it predicts executions, and the expert labels "
            "commands (E2C, EC2C, C2C)"
        )
    path = policy / "train_settings.json"
    if not path.is_file():
        raise _fail(f"{policy} has no train_settings.json: train it with ec2c-gym train")
    return spec, json.loads(path.read_text())


def _seeds(settings: dict[str, Any], demo_seeds: list[int]) -> None:
    start, n = settings["seed_start"], settings["rounds"] * settings["episodes"]
    if start + n > EVAL_SEED_START:
        raise _fail(
            f"the rollout seeds {start} .. {start + n - 1} reach the evaluation seeds "
            f"(from {EVAL_SEED_START}): start lower or roll out fewer"
        )
    shared = sorted(s for s in demo_seeds if start <= s < start + n)
    if shared:
        raise _fail(
            f"the rollout seeds {start} .. {start + n - 1} include the demonstrations' seed "
            f"{shared[0]}: start above {max(demo_seeds)}"
        )


def plan(
    policy: str | Path,
    *,
    rounds: int = DEFAULT_ROUNDS,
    episodes: int = DEFAULT_EPISODES,
    beta: float = DEFAULT_BETA,
    steps: int | None = None,
    seed_start: int | None = None,
    mode: str | None = None,
    latency: float = LATENCY_S,
) -> Plan:
    """The checked request (see :func:`dagger`); reads only."""
    _numbers(rounds, episodes, beta, steps, latency)
    run = Path(policy)
    spec, train_settings = _run(run)
    mode = mode or ("inpaint" if spec.inpaint_k_max else "sync")
    if mode not in MODES or mode == "temporal_ensemble":
        raise _fail(
            f"mode must be one of sync, naive_async, inpaint (a chunk a coin), got {mode!r}"
        )
    demos = Path(spec.dataset)
    if not (demos / EPISODES_SIDECAR).is_file():
        raise _fail(f"the run's demonstrations {demos} are not a finished recording")
    demo_seeds = [int(m["seed"]) for m in load_episode_metadata(demos)]
    if seed_start is None:
        seed_start = max(demo_seeds, default=-1) + 1
    check_int("seed_start", seed_start, 0, error=DaggerError)
    settings = {
        "policy": str(run),
        "env_id": spec.env_id,
        "rounds": rounds,
        "episodes": episodes,
        "beta": float(beta),
        "steps": steps,
        "seed_start": seed_start,
        "mode": mode,
        "latency": float(latency),
    }
    _seeds(settings, demo_seeds)
    camera = {"cameras": spec.cameras, "image_size": spec.image_size}
    recording = {"env_id": spec.env_id, **camera, "camera_fps": FPS // spec.camera_every}
    try:
        writer_spec = part_writer_spec({**recording, "human_model": False}, VCODEC)
        check_first_part(demos, writer_spec, len(demo_seeds), spec.env_id)
    except RecordError as exc:
        raise _fail(f"the run's demonstrations cannot be aggregated: {exc}") from None
    return Plan(run, spec, train_settings, settings, demos, len(demo_seeds), writer_spec)


def _check_out(out: Path, settings: dict[str, Any], resume: bool) -> dict[str, Any]:
    """The state to continue from (a new one for a new ``out``)."""
    if out.exists() and not resume:
        raise _fail(f"{out} exists: pass --resume to continue it, or another --out")
    if not out.exists() or not any(out.iterdir()):
        return {"settings": settings, "rounds": []}
    if not (out / STATE_FILE).is_file():
        raise _fail(f"{out} exists but is no DAgger run (no {STATE_FILE})")
    state = json.loads((out / STATE_FILE).read_text())
    before, now = _fixed(state["settings"]), _fixed(settings)
    if before != now:
        changed = sorted(k for k in now if before.get(k) != now[k])
        raise _fail(f"{out} holds a DAgger run with other settings ({', '.join(changed)})")
    if len(state["rounds"]) > settings["rounds"]:
        raise _fail(f"{out} holds {len(state['rounds'])} rounds, more than {settings['rounds']}")
    state["settings"] = settings
    return state


def _fixed(settings: dict[str, Any]) -> dict[str, Any]:
    """What a resumed run must share with the one it continues: all but the rounds, whose
    seeds are one block each (a finished run goes on with more)."""
    return {k: v for k, v in settings.items() if k != "rounds"}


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
) -> DaggerResult:
    """Runs DAgger from the training run ``policy`` into ``out`` (see the module docstring).

    ``mode``: the executor's (default: ``inpaint`` for a policy trained with the committed
    prefix, else ``sync``; temporal ensembling mixes every chunk into every tick and is
    refused); ``latency`` in seconds; ``ray``: roll out on Ray (``"local"`` or an address;
    the workers read the checkpoints, so on a cluster ``out`` must be shared storage).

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
    )
    if ray is not None:
        try:
            check(ray)
        except ClusterError as exc:
            raise _fail(str(exc)) from None
    out = Path(out)
    state = _check_out(out, p.settings, resume)
    torch.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / STATE_FILE, state)
    try:
        _rounds(p, out, state, ray, progress)
    except RecordError as exc:
        raise _fail(str(exc)) from None
    return DaggerResult(out, state["rounds"], markdown(state))


def _rounds(p: Plan, out: Path, state: dict[str, Any], ray: str | None, progress: bool) -> None:
    """The rounds the state does not hold, each recorded in it once finished."""
    data = out / "data"
    store = Store(data, {"source": "dagger", **_fixed(p.settings)}, resume=data.exists())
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
        raise _fail(str(exc)) from None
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
    setting["policy"] = str(checkpoint)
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
        raise _fail(str(exc)) from None
    task = remote(ray, dagger_block)
    blocks = [seeds[i : i + RAY_BLOCK] for i in range(0, len(seeds), RAY_BLOCK)]
    refs = [task.remote(str(checkpoint), setting, block) for block in blocks]
    for ref in refs:
        yield from ray.get(ref)


def _retrain(p: Plan, out: Path, r: int, state: dict[str, Any], progress: bool) -> dict[str, Any]:
    """The run's backbone and settings trained on the aggregate (resumed if it was killed,
    not again once it finished: its summary is kept in the state)."""
    from ec2c_gym.policies.train import TrainError, train

    if state.get("trained", {}).get("round") == r:
        return state["trained"]
    ts, spec = p.train_settings, p.spec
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
        )
    except TrainError as exc:
        raise _fail(f"round {r}'s training: {exc}") from None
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
