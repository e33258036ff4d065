"""The three kinds of work a study is made of, each cached by its settings.

A study cell is a :class:`Trial`: a :class:`Policy` evaluated in one env setting, mode and
latency; a policy is a backbone trained for one I/O on :class:`Demos`, a recording (or the
union of several, :attr:`Demos.parts`). All three are frozen, hashable dataclasses whose
settings decide their cache folder under a study's output folder (:class:`Cache`):
``data/<env>-<episodes>-<key>`` for the recording (:func:`ec2c_gym.datasets.record.record`),
``runs/<env>-<backbone>-<io>-T<obs>-s<seed>-<key>`` for the training run
(:func:`ec2c_gym.policies.train.train`; ``done.json`` marks a finished one) and
``<run>/eval-<mode>-<key>/eval.json`` for the summary of
:func:`ec2c_gym.policies.evaluate.evaluate`. Every folder holds its ``settings.json``. ``<key>``
is the first 10 hex digits of the SHA-1 of the settings as sorted JSON, leaving out fields at
their default: cells with the same settings share the work, an interrupted piece resumes and a
second run only reads what is cached, but changing a default needs a new ``--out``. Why the key
leaves the defaults out: ``docs/studies.md``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ec2c_gym.datasets.merge import merge_recordings
from ec2c_gym.datasets.record import record
from ec2c_gym.envs.registry import PLUG_BLIND, PLUG_CLEAR
from ec2c_gym.operators.human import HumanModelConfig

Kwargs = tuple[tuple[str, Any], ...]


def kwargs(**values: Any) -> Kwargs:
    """Keyword arguments as a sorted tuple of pairs, so that a frozen dataclass can hold them."""
    return tuple(sorted(values.items()))


def _settings(value: Any) -> Any:
    """A dataclass as a dict of its non-default fields, recursively (what the key hashes)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        settings = {
            f.name: _settings(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if getattr(value, f.name) != f.default
        }
        revision = RECORDING_REVISIONS.get(value.env_id, 1) if isinstance(value, Demos) else 1
        if revision != 1:
            settings["recording_revision"] = revision
        return settings
    if isinstance(value, tuple):
        return [_settings(v) for v in value]
    return value


#: Bumped for a task whenever what its recordings hold changes without a setting changing (a
#: scripted operator's behaviour), so a cache never serves demonstrations of the old one; a
#: revision above 1 is part of the key of its demonstrations and of everything made from them.
#: 2: PlugBlind recorded by PlugBlindOperator, and PlugOperator backing off after a jam.
#: 3: PlugBlindOperator re-aims after the jam instead of taking a side view.
RECORDING_REVISIONS: dict[str, int] = {PLUG_CLEAR: 2, PLUG_BLIND: 3}


def _key(obj: Any) -> str:
    text = json.dumps(_settings(obj), sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:10]


def short_name(env_id: str) -> str:
    """``EC2C-PlugClear-v8`` -> ``PlugClear``."""
    return env_id.split("-")[1] if env_id.count("-") >= 2 else env_id


@dataclass(frozen=True)
class Demos:
    """Recorded demonstrations: ``episodes`` successful episodes from seed ``seed`` on.

    ``env_kwargs`` are the recording env's ``gym.make`` keywords (a payload, a belt speed).
    ``human`` overrides fields of the operator's :class:`~ec2c_gym.operators.human.HumanModelConfig`
    (``kwargs(**NO_VARIATION)``: the same lift every episode). With ``parts``, the
    demonstrations are the union of those recordings (same env id, merged with LeRobot's dataset
    aggregation); ``episodes``, ``env_kwargs``, ``human`` and ``cameras`` are then unused.
    ``expert``: demonstrated by the observation-only expert (``record``'s ``expert``; no human
    model then, so ``human`` is unused).
    """

    env_id: str
    episodes: int = 100
    seed: int = 0
    env_kwargs: Kwargs = ()
    parts: tuple[Demos, ...] = ()
    human: Kwargs = ()
    #: Cameras recorded as video (``record``'s ``cameras``, at its default size and rate).
    cameras: tuple[str, ...] = ()
    expert: bool = False

    @property
    def total(self) -> int:
        return sum(p.total for p in self.parts) if self.parts else self.episodes

    def folder(self, root: Path) -> Path:
        return root / "data" / f"{short_name(self.env_id)}-{self.total}-{_key(self)}"


@dataclass(frozen=True)
class Policy:
    """A training run: ``backbone`` for ``io`` on ``demos`` (``steps`` None: the default;
    ``obs``: ``"state"``, the task state, or ``"images"``, the demonstrations' cameras;
    ``memory`` frames ``memory_stride`` ticks apart: :mod:`ec2c_gym.envs.memory`; ``kept``: the
    task's kept estimate, :mod:`ec2c_gym.envs.beliefs`)."""

    demos: Demos
    io: str
    backbone: str = "mlp"
    obs_history: int = 1
    inpaint: bool = False
    seed: int = 0
    steps: int | None = None
    obs: str = "state"
    memory: int = 0
    memory_stride: int = 15
    memory_of: str = "all"
    kept: bool = False

    def folder(self, root: Path) -> Path:
        name = f"{short_name(self.demos.env_id)}-{self.backbone}-{self.io}"
        name += "-images" if self.obs == "images" else ""
        of = "" if self.memory_of == "all" else self.memory_of
        name += f"-M{self.memory}x{self.memory_stride}{of}" if self.memory else ""
        name += "-kept" if self.kept else ""
        name += f"{'-inpaint' if self.inpaint else ''}-T{self.obs_history}-s{self.seed}"
        return root / "runs" / f"{name}-{_key(self)}"


@dataclass(frozen=True)
class Trial:
    """An evaluation: ``policy`` on ``episodes`` held-out seeds, in ``mode`` at ``latency`` (s).

    ``env_kwargs`` shift the evaluation env from the recording's (default: the recording's own
    keywords); ``start_stage`` starts each episode where the operator begins that stage.
    """

    policy: Policy
    mode: str = "sync"
    latency: float = 0.1
    episodes: int = 50
    env_kwargs: Kwargs | None = None
    start_stage: str | None = None

    @property
    def eval_kwargs(self) -> dict[str, Any]:
        demos = self.policy.demos
        chosen = self.env_kwargs
        if chosen is None:
            chosen = demos.parts[0].env_kwargs if demos.parts else demos.env_kwargs
        return dict(chosen)

    def folder(self, root: Path) -> Path:
        return self.policy.folder(root) / f"eval-{self.mode}-{_key(self)}"


#: Episodes a trial evaluates at once on the vector env, by backbone: batched where the network
#: is the cost. Measured (``benchmarks/bench_eval.py``, docs/benchmarks.md): at 8 the flow runs
#: 2.41 x the serial episodes a minute, the MLP 0.89 x (its chunk costs a millisecond, and the
#: physics bounds it); the rest is unmeasured and stays serial.
BATCHED_EVAL = {"flow": 8}


def eval_envs(trial: Trial) -> int:
    """How many of ``trial``'s episodes run at once: :data:`BATCHED_EVAL` for its backbone, one
    for a policy with a memory or the kept estimate (a single env's wrapper) or a trial from a
    stage start."""
    policy = trial.policy
    if policy.memory or policy.kept or trial.start_stage is not None:
        return 1
    return min(BATCHED_EVAL.get(policy.backbone, 1), trial.episodes)


@dataclass
class Timings:
    """Seconds spent per kind of work in one study run (cached work costs nothing)."""

    record: float = 0.0
    train: float = 0.0
    evaluate: float = 0.0
    done: dict[str, int] = field(default_factory=lambda: {"record": 0, "train": 0, "evaluate": 0})

    def add(self, kind: str, seconds: float) -> None:
        setattr(self, kind, getattr(self, kind) + seconds)
        self.done[kind] += 1

    def merge(self, other: Timings) -> None:
        """Adds the work another cache did (a Ray task's)."""
        for kind, count in other.done.items():
            setattr(self, kind, getattr(self, kind) + getattr(other, kind))
            self.done[kind] += count


#: The file each kind of work writes last: its presence means the work is done.
_MARKERS: dict[type, str] = {Demos: "settings.json", Policy: "done.json", Trial: "eval.json"}


class Cache:
    """Does a study's work under ``root``, each piece once (see the module doc); ``device``:
    where training and evaluation run (not part of any key: a cell is the same work on any)."""

    def __init__(self, root: str | Path, progress: bool = True, device: str = "cpu") -> None:
        self.root = Path(root)
        self.progress = progress
        self.device = device
        self.timings = Timings()

    def has(self, item: Demos | Policy | Trial) -> bool:
        """Whether ``item``'s work is done: its folder holds its marker, written last."""
        return (item.folder(self.root) / _MARKERS[type(item)]).is_file()

    def ensure(self, item: Demos | Policy | Trial) -> None:
        """Does ``item``'s work unless it is cached (its inputs' work first)."""
        {Demos: self.demos, Policy: self.policy, Trial: self.trial}[type(item)](item)  # type: ignore[operator]

    def demos(self, demos: Demos) -> Path:
        """The dataset folder of ``demos``, recorded (or merged) first if it is not complete."""

        out = demos.folder(self.root)
        if self.has(demos):
            return out
        t = time.perf_counter()
        if demos.parts:
            merge_recordings([self.demos(p) for p in demos.parts], out)
        else:
            record(
                demos.env_id,
                demos.episodes,
                out,
                seed=demos.seed,
                human_config=HumanModelConfig(**dict(demos.human)),
                env_kwargs=dict(demos.env_kwargs),
                cameras=demos.cameras,
                resume=out.exists(),
                expert=demos.expert,
                progress=self.progress,
            )
        (out / _MARKERS[Demos]).write_text(json.dumps(asdict(demos), indent=1, default=str))
        self.timings.add("record", time.perf_counter() - t)
        return out

    def policy(self, policy: Policy) -> Path:
        """The run folder of ``policy``, trained (or its training resumed) first if needed."""
        from ec2c_gym.policies.train import train

        out = policy.folder(self.root)
        if self.has(policy):
            return out
        data = self.demos(policy.demos)
        t = time.perf_counter()
        result = train(
            data,
            policy.io,
            out,
            policy=policy.backbone,
            obs_history=policy.obs_history,
            inpaint=policy.inpaint,
            steps=policy.steps,
            seed=policy.seed,
            eval_every=None if policy.steps is None else max(1, min(250, policy.steps // 2)),
            resume=out.exists(),
            progress=self.progress,
            obs=policy.obs,
            memory=policy.memory,
            memory_stride=policy.memory_stride,
            memory_of=policy.memory_of,
            kept=policy.kept,
            device=self.device,
        )
        (out / "settings.json").write_text(json.dumps(asdict(policy), indent=1, default=str))
        summary = {k: v for k, v in asdict(result).items() if k != "out"}
        (out / _MARKERS[Policy]).write_text(json.dumps(summary, indent=1))
        self.timings.add("train", time.perf_counter() - t)
        return out

    def trial(self, trial: Trial) -> dict[str, Any]:
        """The evaluation summary of ``trial`` (``eval.json``'s content), evaluated if needed."""
        from ec2c_gym.policies.evaluate import evaluate

        out = trial.folder(self.root)
        cached = out / _MARKERS[Trial]
        if self.has(trial):
            return json.loads(cached.read_text())
        run = self.policy(trial.policy)
        t = time.perf_counter()
        evaluate(
            run,
            episodes=trial.episodes,
            mode=trial.mode,
            latency=trial.latency,
            start_stage=trial.start_stage,
            env_kwargs=trial.eval_kwargs,
            out=out,
            progress=self.progress,
            device=self.device,
            num_envs=eval_envs(trial),
        )
        (out / "settings.json").write_text(json.dumps(asdict(trial), indent=1, default=str))
        self.timings.add("evaluate", time.perf_counter() - t)
        return json.loads(cached.read_text())


__all__ = [
    "BATCHED_EVAL",
    "Cache",
    "Demos",
    "Kwargs",
    "Policy",
    "Timings",
    "Trial",
    "eval_envs",
    "kwargs",
    "short_name",
]
