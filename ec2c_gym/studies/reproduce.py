"""``ec2c-gym reproduce``: run one of the paper's tables and print ours beside the paper's.

:func:`reproduce` builds the table (:mod:`ec2c_gym.studies.tables`; :data:`STUDIES` names the
tables and sweeps) for each training seed, does every cell's work through the
:class:`~ec2c_gym.studies.cells.Cache` (record, train, evaluate; each piece once, cached by its
settings, so a second run only reads results), then writes ``<out>/<table>.md`` (ours beside
the paper's), ``<out>/<table>.json`` (every cell's numbers per seed) and ``<out>/<table>.png``
(:mod:`.figures`); with the tasks' ceilings in ``<out>/ceilings.json`` a row under the table
and the figure show them (:mod:`.ceiling_row`). A count cell reads ``k/n [low, high]`` with its
Wilson 95 % interval for one training seed; over several seeds the mean ± sd of the per-seed
counts, each seed's count, and the count pooled over the seeds with its Wilson interval (the one
to compare for a conditional cell, whose denominators differ between seeds). A value cell
(jerk, jumps) gives the mean over seeds (± sd). An unknown table or backbone, ``seeds`` < 1 or
an unreachable Ray raise :class:`ReproduceError`. What each file holds: ``docs/studies.md``.
"""

from __future__ import annotations

import json
import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ec2c_gym.chunking.report import wilson
from ec2c_gym.cluster import ClusterError, check
from ec2c_gym.datasets.views import OBS_INPUTS
from ec2c_gym.envs.registry import entry
from ec2c_gym.robot.config import check_int
from ec2c_gym.studies.ceiling_row import ceiling_row, table_ceilings
from ec2c_gym.studies.cells import Cache
from ec2c_gym.studies.distributed import run_on_ray
from ec2c_gym.studies.expectations import expected_line
from ec2c_gym.studies.figures import plot
from ec2c_gym.studies.sweeps import SWEEPS
from ec2c_gym.studies.tables import TABLES, Budget, Cell, Table

#: Every study by name: the paper's tables, then the sweeps past them.
STUDIES = {**TABLES, **SWEEPS}


class ReproduceError(ValueError):
    """A reproduction cannot run: an unknown table, backbone or seed count."""


@dataclass
class Result:
    """One reproduced table: its markdown, its cells' numbers, and the seconds it took."""

    table: Table
    markdown: str
    cells: list[dict[str, Any]]
    seconds: float


def _count(summary: dict[str, Any], cell: Cell) -> tuple[int, int]:
    """(successes, episodes) of a count cell, among the ``given`` stage's episodes if any."""
    reports = summary["reports"]
    if cell.given is not None:
        reports = [r for r in reports if r["stages"][cell.given]]
    if cell.read == "success":
        flags = [r["success"] for r in reports]
    else:
        flags = [r["stages"][cell.read] for r in reports]
    return sum(flags), len(flags)


def _is_count(cell: Cell) -> bool:
    """Success and stages are counts; anything else is a summary value (jerk, a jump)."""

    stages = entry(cell.trial.policy.demos.env_id).env_class.task_class.stage_names
    return cell.read == "success" or cell.read in stages


def _format(cell: Cell, summaries: list[dict[str, Any]]) -> tuple[str, dict[str, Any]]:
    """The cell's text and its numbers, from one evaluation summary per training seed."""
    if _is_count(cell):
        counts = [_count(s, cell) for s in summaries]
        ks, ns = [k for k, _ in counts], [n for _, n in counts]
        k, n = sum(ks), sum(ns)
        low, high = wilson(k, n)
        pooled = f"{k}/{n}" + (f" [{low:.2f}, {high:.2f}]" if n else "")
        if len(counts) == 1:
            text = pooled
        else:
            mean, sd = statistics.mean(ks), statistics.stdev(ks)
            text = f"{mean:.1f} ± {sd:.1f} ({', '.join(map(str, ks))}); pooled {pooled}"
        return text, {"counts": ks, "episodes": ns}
    values = [float(s[cell.read]) for s in summaries]
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return "-", {"values": values}
    text = f"{statistics.mean(finite):.1f}"
    if len(finite) > 1:
        text += f" ± {statistics.stdev(finite):.1f}"
    return text, {"values": values}


def _markdown(
    table: Table,
    texts: list[list[str]],
    seeds: int,
    budget: Budget,
    seconds: float,
    ceilings: str | None = None,
    work_seconds: float | None = None,
) -> str:
    header = "| | " + " | ".join(table.columns) + " |"
    lines = [
        f"## {table.name}: {table.title}",
        "",
        f"Backbone {budget.backbone}, {seeds} training seed(s)"
        + (
            ", camera policies (the tasks' cameras, no task state)"
            if budget.obs == "images"
            else ""
        )
        + "; each cell: ours (paper).",
        "",
        header,
        "|---" * (len(table.columns) + 1) + "|",
    ]
    for row, row_texts in zip(table.rows, texts, strict=True):
        shown = [
            f"{t} ({c.paper})" if c.paper else t for t, c in zip(row_texts, row.cells, strict=True)
        ]
        lines.append(f"| {row.label} | " + " | ".join(shown) + " |")
    if ceilings is not None:
        lines.append(ceilings)
    lines += ["", expected_line(table.expected_file or table.name)]
    if table.notes:
        lines += ["", f"Notes: {table.notes}"]
    took = f"Took {seconds / 60:.1f} min here (cached work counts nothing)"
    if work_seconds is not None and work_seconds > seconds + 1.0:
        took += f"; the runs that did this folder's work took {work_seconds / 60:.1f} min"
    lines += ["", took + "."]
    return "\n".join(lines) + "\n"


def _work_seconds(previous: Path, settings: dict, seconds: float, worked: bool) -> float:
    """The seconds of every run that did work in this folder for this table and ``settings``
    (seeds, backbone, obs, quick): the previous record's (its ``work_seconds``, or its
    ``seconds`` if it did work), plus this run's if it did any. A rerun from the cache so keeps
    the figure of the runs that did the work; a record of other settings, or one that cannot
    be read, counts nothing."""
    earlier = 0.0
    try:
        record = json.loads(previous.read_text())
        if all(record.get(k) == v for k, v in settings.items()):
            if "work_seconds" in record:
                earlier = float(record["work_seconds"])
            elif any(record.get("work_done", {}).values()):
                earlier = float(record["seconds"])
    except (OSError, ValueError, TypeError, AttributeError, KeyError):
        earlier = 0.0
    return earlier + (seconds if worked else 0.0)


def reproduce(
    name: str,
    out: str | Path,
    *,
    seeds: int = 1,
    quick: bool = False,
    backbone: str = "mlp",
    ray: str | None = None,
    progress: bool = True,
    obs: str = "state",
) -> Result:
    """Runs study ``name`` (a key of :data:`STUDIES`); see the module doc. ``obs="images"``:
    camera policies on demonstrations recorded with the tasks' cameras
    (:class:`~ec2c_gym.studies.tables.Budget`).

    ``ray`` (``"local"`` or a cluster's address) does the work as Ray tasks first
    (:mod:`ec2c_gym.studies.distributed`); the table is then read from the cache as locally.

    Raises:
        ReproduceError: an unknown table, backbone or ``obs``, ``seeds`` < 1, or a Ray that
            cannot be reached.
    """
    from ec2c_gym.policies.backbones import BACKBONES

    if name not in STUDIES:
        raise ReproduceError(f"table must be one of {', '.join(STUDIES)}, got {name!r}")
    if backbone not in BACKBONES:
        raise ReproduceError(f"backbone must be one of {', '.join(BACKBONES)}, got {backbone!r}")
    check_int("seeds", seeds, 1, error=ReproduceError)
    if obs not in OBS_INPUTS:
        raise ReproduceError(f"obs must be one of {', '.join(OBS_INPUTS)}, got {obs!r}")
    if ray is not None:
        try:
            check(ray)
        except ClusterError as exc:
            raise ReproduceError(str(exc)) from None
    budget = Budget(backbone=backbone, quick=quick, obs=obs)
    out = Path(out)
    cache = Cache(out, progress=progress)
    t0 = time.perf_counter()
    tables = [STUDIES[name](budget).with_seed(s) for s in range(seeds)]
    trials = [t for table in tables for t in table.trials()]
    if ray is not None:
        try:
            run_on_ray(cache, trials, ray, progress)
        except ClusterError as exc:
            raise ReproduceError(str(exc)) from None
    for i, trial in enumerate(dict.fromkeys(trials), 1):
        if progress:
            policy = trial.policy
            print(
                f"[{name} {i}/{len(set(trials))}] {policy.demos.env_id} {policy.backbone} "
                f"{policy.io} T{policy.obs_history} seed {policy.seed} {trial.mode} "
                f"{trial.latency:g} s {trial.start_stage or ''}",
                flush=True,
            )
        cache.trial(trial)
    out.mkdir(parents=True, exist_ok=True)
    ceilings = table_ceilings(tables[0], out, quick=quick, progress=progress)
    seconds = time.perf_counter() - t0
    texts, cells = [], []
    for r, row in enumerate(tables[0].rows):
        row_texts = []
        for c, cell in enumerate(row.cells):
            per_seed = [cache.trial(table.rows[r].cells[c].trial) for table in tables]
            text, numbers = _format(cell, per_seed)
            row_texts.append(text)
            column = tables[0].columns[c]
            cells.append({"row": row.label, "column": column, "text": text, **numbers})
        texts.append(row_texts)
    worked = any(cache.timings.done.values())
    settings = {"seeds": seeds, "backbone": backbone, "obs": obs, "quick": quick}
    work_seconds = _work_seconds(out / f"{name}.json", settings, seconds, worked)
    ceiling_text = None if ceilings is None else ceiling_row(ceilings)
    markdown = _markdown(tables[0], texts, seeds, budget, seconds, ceiling_text, work_seconds)
    (out / f"{name}.md").write_text(markdown)
    timing = {k: getattr(cache.timings, k) for k in ("record", "train", "evaluate")}
    record = {
        "table": name,
        **settings,
        "seconds": seconds,
        "work_seconds": work_seconds,
        "seconds_by_kind": timing,
        "work_done": cache.timings.done,
        "cells": cells,
        "ceilings": ceilings,
    }
    partial = out / f".{name}.json.partial"  # replaced whole: an interrupted write loses nothing
    partial.write_text(json.dumps(record, indent=1))
    partial.replace(out / f"{name}.json")
    plot(tables[0], cells, out / f"{name}.png", ceilings)
    return Result(tables[0], markdown, cells, seconds)


__all__ = ["STUDIES", "ReproduceError", "Result", "reproduce"]
