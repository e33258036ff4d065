"""``ec2c-gym reproduce ceilings``: how well each task can be done from a policy's own inputs.

A learned result says something about an I/O only where the task is solvable from that policy's
inputs. For every registered id, on held-out seeds (from
:data:`EVAL_SEED_START`, the learned policies' evaluation seeds,
disjoint from every recording seed), :func:`ceilings` counts the successes of the scripted
operator in each :data:`CEILINGS` column: privileged (the true state) or observation-only
(:class:`~ec2c_gym.operators.observed.ObservationOnly`: the EC observation with the task state),
bare or with the human model, closed loop at 60 Hz or through the paper's chunked protocol (0.1 s
latency, 20 Hz, horizon 30, execute 15, 3x interpolation; the observation-only planner plans on
what the observation shows, :class:`~ec2c_gym.chunking.planner.ObservedStart`). It writes
``<out>/ceilings.md`` (the table as the other reproduce tables read, Wilson 95 % intervals) and
``<out>/ceilings.json``. :func:`ceiling_at` runs one column at another setting (a sweep's
keywords or latency) on the same seeds, kept beside the table's cells; every kept cell names
:data:`REVISION`. Bad arguments raise :class:`CeilingsError`.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import importlib.metadata
import json
import multiprocessing
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
from tqdm import tqdm

from ec2c_gym.chunking.planner import ObservedStart, operator_chunk_runner
from ec2c_gym.chunking.report import EVAL_SEED_START, wilson
from ec2c_gym.envs.registry import REGISTRY
from ec2c_gym.operators.base import ScriptedOperator, rollout
from ec2c_gym.operators.human import make_human_operator
from ec2c_gym.operators.lookup import make_operator
from ec2c_gym.operators.observed import ObservationOnly
from ec2c_gym.robot.checks import check_int
from ec2c_gym.studies.expectations import expected_line

#: The chunked protocol's latency (s): the paper's deployment, as the learned tables use.
LATENCY_S = 0.1
#: Episodes a cell: the evaluation protocol's 50, and the quick form's.
EPISODES, QUICK_EPISODES = 50, 2
#: What a cell runs besides the env id (the scripted operators, the observer's beliefs, the
#: chunk planner) changes without an id bump, so every kept cell and ``ceilings.json`` carry
#: this revision and a cache written by another one is run again rather than read. Bumped with
#: any change of their behaviour; 2: the planner that keeps what earlier frames showed, feels
#: Wipe's pad and is told sync's holds.
REVISION = 2


class CeilingsError(ValueError):
    """The ceilings cannot run: bad arguments."""


@dataclass(frozen=True)
class Ceiling:
    """One column: which operator, reading what, executed how.

    ``observed``: the operator reads the observation only (else the true state); ``human``: the
    human model drives it; ``mode``: the chunked protocol's mode (None: one command a tick).
    """

    label: str
    observed: bool
    human: bool = False
    mode: str | None = None

    def operator(self, env_id: str) -> ScriptedOperator:
        """A fresh operator of this column for ``env_id``."""
        op = make_human_operator(env_id) if self.human else make_operator(env_id)
        return ObservationOnly(op) if self.observed else op


#: The columns, in the table's order.
CEILINGS = (
    Ceiling("privileged 60 Hz", observed=False),
    Ceiling("observed 60 Hz", observed=True),
    Ceiling("observed 60 Hz, human model", observed=True, human=True),
    Ceiling("privileged chunked sync", observed=False, mode="sync"),
    Ceiling("privileged chunked inpaint", observed=False, mode="inpaint"),
    Ceiling("observed chunked sync", observed=True, mode="sync"),
    Ceiling("observed chunked inpaint", observed=True, mode="inpaint"),
)

#: The columns by label.
COLUMNS = {c.label: c for c in CEILINGS}

TITLE = "Ceilings: the scripted operator from the true state and from the policy's observation"
NOTES = (
    "observed = the EC observation with the task state (obs_mode EC, T_obs 1, camera "
    "perception), read through BeliefView; the chunked columns: 0.1 s latency, 20 Hz, H 30, "
    "E 15, 3x interpolation; the observed planner plans on the observation's beliefs "
    "(ObservedStart), which keeps what earlier inference frames showed (PlugBlind's holes "
    "last seen clear of the occlusion, Wipe's felt pad drop): it bounds a policy with a "
    "memory; a T_obs 1 policy has none. What the beliefs cannot hold: docs/operators.md."
)


def run_ceiling(
    env_id: str,
    ceiling: Ceiling,
    seeds: Sequence[int],
    env_kwargs: dict[str, Any] | None = None,
    latency: float = LATENCY_S,
) -> list[bool]:
    """Success per seed of one cell, on ``gym.make(env_id, **env_kwargs)``; a chunked column
    at ``latency`` (s)."""
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        if ceiling.mode is None:
            return [rollout(env, ceiling.operator(env_id), s, record=False).success for s in seeds]
        start = ObservedStart() if ceiling.observed else None
        runner, _ = operator_chunk_runner(
            env, lambda: ceiling.operator(env_id), ceiling.mode, latency, start=start
        )
        return [runner.run_episode(s).success for s in seeds]
    finally:
        env.close()


def _text(k: int, n: int) -> str:
    low, high = wilson(k, n)
    return f"{k}/{n} [{low:.2f}, {high:.2f}]"


def markdown(
    cells: list[dict[str, Any]], episodes: int, seconds: float, measured: dict | None = None
) -> str:
    """The table in the reproduce tables' layout (one row per id); ``measured``: the package
    version and date of the run, as the record keeps them."""
    labels = [c.label for c in CEILINGS]
    lines = [
        f"## ceilings: {TITLE}",
        "",
        f"{episodes} held-out episodes a cell, seeds from {EVAL_SEED_START:,}; each cell: "
        "successes, Wilson 95 % interval.",
        "",
        *(
            [f"Measured with ec2c-gym {measured['version']}, {measured['date']}.", ""]
            if measured
            else []
        ),
        "| | " + " | ".join(labels) + " |",
        "|---" * (len(labels) + 1) + "|",
    ]
    for env_id in REGISTRY:
        row = {c["column"]: c["text"] for c in cells if c["row"] == env_id}
        lines.append(f"| {env_id} | " + " | ".join(row[label] for label in labels) + " |")
    lines += ["", expected_line("ceilings"), "", f"Notes: {NOTES}"]
    lines += ["", f"Took {seconds / 60:.1f} min here."]
    return "\n".join(lines) + "\n"


def _cell_path(
    cache: Path,
    env_id: str,
    ceiling: Ceiling,
    seeds: Sequence[int],
    env_kwargs: dict[str, Any] | None = None,
    latency: float = LATENCY_S,
) -> Path:
    slug = ceiling.label.replace(" ", "_").replace(",", "")
    # The table's own setting keeps the plain name; another one names its keywords and latency.
    setting = "".join(f"__{k}={_value_slug(v)}" for k, v in sorted((env_kwargs or {}).items()))
    if ceiling.mode is not None and latency != LATENCY_S:
        setting += f"__latency={_value_slug(latency)}"
    return cache / f"{env_id}__{slug}{setting}__{seeds[0]}_{len(seeds)}__r{REVISION}.json"


def _value_slug(value: Any) -> str:
    """A keyword's value as a file name's part: a number as ``:g`` writes it (0.5, not
    np.float64(0.5)), a plain word as it is, anything else by a short hash of its repr."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return f"{float(value):g}"
    text = str(value)
    if isinstance(value, str) and re.fullmatch(r"[A-Za-z0-9._-]+", text):
        return text
    return hashlib.sha1(repr(value).encode()).hexdigest()[:10]


def _write_cell(path: Path, flags: list[bool]) -> None:
    """Atomically: a killed run leaves no cell."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(flags))
    tmp.replace(path)


def _run_cell(job: tuple[str, int, list[int], str]) -> tuple[str, int]:
    """Runs one cell of the table and writes its flags to ``path``."""
    env_id, column, seeds, path = job
    _write_cell(Path(path), run_ceiling(env_id, CEILINGS[column], seeds))
    return env_id, column


def ceiling_at(
    out: str | Path,
    env_id: str,
    label: str,
    episodes: int,
    env_kwargs: dict[str, Any] | None = None,
    latency: float = LATENCY_S,
) -> tuple[int, int]:
    """One column's (successes, episodes) at a setting the table does not hold (keywords of
    ``gym.make``, a chunked column's latency): a sweep's column. Run on the table's held-out
    seeds and kept beside its cells in ``<out>/ceilings_cells/``. ``CeilingsError`` for a
    label that is no column."""
    if label not in COLUMNS:
        raise CeilingsError(f"no ceilings column {label!r}; the columns: {list(COLUMNS)}")
    check_int("episodes", episodes, 1, error=CeilingsError)
    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        raise CeilingsError(f"env_kwargs must be a dict, got {type(env_kwargs).__name__}")
    # A 60 Hz column ignores the latency: its cell's name and its run leave it out.
    ceiling = COLUMNS[label]
    seeds = [EVAL_SEED_START + i for i in range(episodes)]
    cache = Path(out) / "ceilings_cells"
    cache.mkdir(parents=True, exist_ok=True)
    path = _cell_path(cache, env_id, ceiling, seeds, env_kwargs, latency)
    if not path.exists():
        _write_cell(path, run_ceiling(env_id, ceiling, seeds, env_kwargs, latency))
    return sum(json.loads(path.read_text())), episodes


def ceilings(
    out: str | Path,
    *,
    episodes: int | None = None,
    quick: bool = False,
    progress: bool = True,
    jobs: int = 1,
) -> str:
    """Runs every cell (see the module docstring) in ``jobs`` processes; returns the markdown it
    wrote. Each finished cell is kept under ``<out>/ceilings_cells/``, so an interrupted run
    resumes where it stopped."""
    n = episodes if episodes is not None else QUICK_EPISODES if quick else EPISODES
    check_int("episodes", n, 1, error=CeilingsError)
    check_int("jobs", jobs, 1, 64, error=CeilingsError)
    seeds = [EVAL_SEED_START + i for i in range(n)]
    out = Path(out)
    cache = out / "ceilings_cells"
    cache.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    work = [
        (env_id, i, seeds, str(_cell_path(cache, env_id, c, seeds)))
        for env_id in REGISTRY
        for i, c in enumerate(CEILINGS)
    ]
    todo = [job for job in work if not Path(job[3]).exists()]
    bar = tqdm(
        total=len(work), initial=len(work) - len(todo), desc="ceilings", disable=not progress
    )
    if jobs == 1:
        for job in todo:
            _run_cell(job)
            bar.update()
    else:
        # One thread per process: the cells are independent episodes (Torch is not involved).
        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            for _ in pool.imap_unordered(_run_cell, todo):
                bar.update()
    bar.close()
    cells = []
    for env_id, column, _, path in work:
        flags = json.loads(Path(path).read_text())
        k = sum(flags)
        label = CEILINGS[column].label
        cells.append(
            {
                "row": env_id,
                "column": label,
                "text": _text(k, n),
                "counts": [k],
                "episodes": [n],
                "success": flags,
            }
        )
    seconds = time.perf_counter() - t0
    measured = {
        "version": importlib.metadata.version("ec2c-gym"),
        "date": dt.date.today().isoformat(),
    }
    text = markdown(cells, n, seconds, measured)
    (out / "ceilings.md").write_text(text)
    record = {
        "table": "ceilings",
        "measured": measured,
        "revision": REVISION,
        "episodes": n,
        "quick": quick,
        "seeds": seeds,
        "seconds": seconds,
        "cells": cells,
    }
    (out / "ceilings.json").write_text(json.dumps(record, indent=1))
    return text


__all__ = [
    "CEILINGS",
    "COLUMNS",
    "LATENCY_S",
    "REVISION",
    "Ceiling",
    "CeilingsError",
    "ceiling_at",
    "ceilings",
    "markdown",
    "run_ceiling",
]
