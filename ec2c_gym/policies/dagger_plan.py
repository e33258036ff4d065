"""A DAgger request checked before anything is written: :func:`plan` and :class:`Plan`.

:func:`plan` reads a training run (its spec, ``train_settings.json`` and demonstrations) and
the command's numbers and returns the :class:`Plan` ``ec2c-gym dagger`` runs, or raises
:class:`DaggerError` (one line): a run without a spec or training settings, an id with no
observation-only expert, an E2E policy (its targets are executions, the expert labels
commands), rounds, episodes or steps that are no positive integers, a beta outside [0, 1], a
mode that is not a chunk a coin (temporal ensembling), rollout seeds that reach
:data:`EVAL_SEED_START` or hold a demonstration's, demonstrations the recorder cannot
aggregate. :func:`check_out` refuses an existing output folder unless it is resumed with the
same settings (:func:`fixed_settings`: all but ``rounds``, which may grow); :func:`beta_at` is
the expert's share of a round.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ec2c_gym.chunking.report import EVAL_SEED_START
from ec2c_gym.chunking.runner import MODES
from ec2c_gym.datasets.parts import (
    EPISODES_SIDECAR,
    FPS,
    VCODEC,
    RecordError,
    check_first_part,
    load_episode_metadata,
)
from ec2c_gym.datasets.record import part_writer_spec
from ec2c_gym.envs.registry import REGISTRY
from ec2c_gym.policies.spec import PolicySpec, run_spec
from ec2c_gym.robot.checks import check_int, check_seconds
from ec2c_gym.torch_device import resolve_device

#: Rounds, episodes a round and the decay of beta by default.
DEFAULT_ROUNDS, DEFAULT_EPISODES, DEFAULT_BETA = 3, 20, 0.5
#: The latency (s) by default: the ceilings' and ``ec2c-gym eval``'s.
LATENCY_S = 0.1
#: The run's state, with its settings and a record a round.
STATE_FILE = "dagger.json"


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
    #: Where the learner rolls out and retrains (resolved; not a setting a resume must share).
    device: str = "cpu"

    @property
    def seeds(self) -> range:
        s = self.settings
        return range(s["seed_start"], s["seed_start"] + s["rounds"] * s["episodes"])


def dagger_error(message: str) -> DaggerError:
    return DaggerError(message.replace("\n", " "))


def _numbers(rounds: Any, episodes: Any, beta: Any, steps: Any, latency: Any) -> None:
    check_int("rounds", rounds, 1, error=DaggerError)
    check_int("episodes", episodes, 1, error=DaggerError)
    if steps is not None:
        check_int("steps", steps, 1, error=DaggerError)
    ok = isinstance(beta, int | float) and not isinstance(beta, bool) and 0 <= beta <= 1
    if not ok:
        raise dagger_error(f"beta must be a number in [0, 1], got {beta!r}")
    check_seconds("latency", latency, dagger_error)


def _run(policy: Path) -> tuple[PolicySpec, dict[str, Any]]:
    """The run's spec and training settings: an ``ec2c-gym train`` run on a registered id."""
    try:
        spec = run_spec(policy)
    except ValueError as exc:
        raise dagger_error(str(exc)) from None
    if spec.env_id not in REGISTRY:
        raise dagger_error(
            f"{policy} was trained on {spec.env_id}, which has no observation-only expert "
            f"(the registered ids: {', '.join(REGISTRY)})"
        )
    if spec.io == "E2E":
        raise dagger_error(
            f"{policy} is an E2E policy: it predicts executions, and the expert labels "
            "commands (E2C, EC2C, C2C)"
        )
    for name in ("train_settings.json", "split.json"):
        if not (policy / name).is_file():
            raise dagger_error(f"{policy} has no {name}: train it with ec2c-gym train")
    return spec, json.loads((policy / "train_settings.json").read_text())


def _seeds(settings: dict[str, Any], demo_seeds: list[int]) -> None:
    start, n = settings["seed_start"], settings["rounds"] * settings["episodes"]
    if start + n > EVAL_SEED_START:
        raise dagger_error(
            f"the rollout seeds {start} .. {start + n - 1} reach the evaluation seeds "
            f"(from {EVAL_SEED_START}): start lower or roll out fewer"
        )
    shared = sorted(s for s in demo_seeds if start <= s < start + n)
    if shared:
        raise dagger_error(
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
    device: str = "auto",
) -> Plan:
    """The checked request (see :func:`dagger`); reads only."""
    _numbers(rounds, episodes, beta, steps, latency)
    try:
        device = resolve_device(device)
    except ValueError as exc:
        raise dagger_error(str(exc)) from None
    run = Path(policy)
    spec, train_settings = _run(run)
    mode = mode or spec.default_mode
    if mode not in MODES or mode == "temporal_ensemble":
        raise dagger_error(
            f"mode must be one of sync, naive_async, inpaint (a chunk a coin), got {mode!r}"
        )
    demos = Path(spec.dataset)
    if not (demos / EPISODES_SIDECAR).is_file():
        raise dagger_error(f"the run's demonstrations {demos} are not a finished recording")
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
        raise dagger_error(f"the run's demonstrations cannot be aggregated: {exc}") from None
    return Plan(run, spec, train_settings, settings, demos, len(demo_seeds), writer_spec, device)


def check_out(out: Path, settings: dict[str, Any], resume: bool) -> dict[str, Any]:
    """The state to continue from (a new one for a new ``out``)."""
    if out.exists() and not resume:
        raise dagger_error(f"{out} exists: pass --resume to continue it, or another --out")
    if not out.exists() or not any(out.iterdir()):
        return {"settings": settings, "rounds": []}
    if not (out / STATE_FILE).is_file():
        raise dagger_error(f"{out} exists but is no DAgger run (no {STATE_FILE})")
    state = json.loads((out / STATE_FILE).read_text())
    before, now = fixed_settings(state["settings"]), fixed_settings(settings)
    if before != now:
        changed = sorted(k for k in now if before.get(k) != now[k])
        raise dagger_error(f"{out} holds a DAgger run with other settings ({', '.join(changed)})")
    if len(state["rounds"]) > settings["rounds"]:
        raise dagger_error(
            f"{out} holds {len(state['rounds'])} rounds, more than {settings['rounds']}"
        )
    state["settings"] = settings
    return state


def fixed_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """What a resumed run must share with the one it continues: all but the rounds, whose
    seeds are one block each (a finished run goes on with more)."""
    return {k: v for k, v in settings.items() if k != "rounds"}


__all__ = [
    "DEFAULT_BETA",
    "DEFAULT_EPISODES",
    "DEFAULT_ROUNDS",
    "LATENCY_S",
    "STATE_FILE",
    "DaggerError",
    "Plan",
    "beta_at",
    "check_out",
    "dagger_error",
    "fixed_settings",
    "plan",
]
