"""``ec2c-gym reproduce``: run one of the paper's tables and print ours beside the paper's.

:func:`reproduce` builds the table (:mod:`ec2c_gym.studies.tables`; :data:`STUDIES` names the
tables and sweeps) for each training seed, does every cell's work through the
:class:`~ec2c_gym.studies.cells.Cache` (record, train, evaluate; each piece once, cached by its
settings), then writes ``<out>/<table>.md`` (ours beside the paper's), ``<out>/<table>.json``
(every cell's numbers per seed) and ``<out>/<table>.png`` (:mod:`.figures`), with the tasks'
ceilings from ``<out>/ceilings.json`` under them (:mod:`.ceiling_row`). A count cell reads
``k/n [low, high]``: successes pooled over the seeds, Wilson 95 %; a value cell the mean over
seeds (± sd). A record names its env ids, version and date; :func:`render` writes a table again
from it. ``backbone="recipe"``: each cell its task's recipe
(:class:`~ec2c_gym.studies.tables.Budget`), read against ``expected/<table>_recipe.md``. An
unknown table or backbone, a missing expected outcome, ``seeds`` < 1 or an unreachable Ray
raise :class:`ReproduceError`. What each file holds: ``docs/studies.md``.
"""

from __future__ import annotations

import datetime as dt
import importlib.metadata
import json
import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ec2c_gym.chunking.report import wilson
from ec2c_gym.cluster import ClusterError, check
from ec2c_gym.datasets.training_view import OBS_INPUTS
from ec2c_gym.envs.registry import entry
from ec2c_gym.robot.checks import check_int
from ec2c_gym.studies.ceiling_row import Ceilings, ceiling_row, table_ceilings
from ec2c_gym.studies.cells import Cache, short_name
from ec2c_gym.studies.distributed import run_on_ray
from ec2c_gym.studies.expectations import expected_line
from ec2c_gym.studies.expectations import path as expectations_path
from ec2c_gym.studies.figures import plot
from ec2c_gym.studies.sweeps import SWEEPS
from ec2c_gym.studies.tables import RECIPE, TABLES, Budget, Cell, Table
from ec2c_gym.torch_device import resolve_device

#: Every study by name: the paper's tables, then the sweeps past them.
STUDIES = {**TABLES, **SWEEPS}


class ReproduceError(ValueError):
    """A reproduction cannot run: an unknown table, backbone or seed count."""


def measured_on(table: Table) -> dict[str, Any]:
    """What a record names its measurement by: the env ids of its cells, the package version
    and today's date."""
    ids = dict.fromkeys(t.policy.demos.env_id for t in table.trials())
    version = importlib.metadata.version("ec2c-gym")
    return {"ids": list(ids), "version": version, "date": dt.date.today().isoformat()}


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


def _numbers(cell: Cell, summaries: list[dict[str, Any]]) -> dict[str, Any]:
    """The cell's numbers, from one evaluation summary per training seed: a count cell's
    ``counts`` and ``episodes`` per seed, a value cell's ``values``."""
    if _is_count(cell):
        counts = [_count(s, cell) for s in summaries]
        return {"counts": [k for k, _ in counts], "episodes": [n for _, n in counts]}
    return {"values": [float(s[cell.read]) for s in summaries]}


def cell_text(numbers: dict[str, Any]) -> str:
    """A cell as the table shows it: a count pooled over the training seeds with its Wilson
    95 % interval (``43/60 [0.59, 0.81]``; the per-seed counts are in the json), a value's
    mean over seeds (± sd), or ``-`` where no value is finite."""
    if "counts" in numbers:
        k, n = sum(numbers["counts"]), sum(numbers["episodes"])
        if not n:
            return "0/0"
        low, high = wilson(k, n)
        return f"{k}/{n} [{low:.2f}, {high:.2f}]"
    finite = [v for v in numbers["values"] if math.isfinite(v)]
    if not finite:
        return "-"
    text = f"{statistics.mean(finite):.1f}"
    if len(finite) > 1:
        text += f" ± {statistics.stdev(finite):.1f}"
    return text


def _markdown(
    table: Table,
    texts: list[list[str]],
    seeds: int,
    budget: Budget,
    seconds: float,
    ceilings: str | None = None,
    work_seconds: float | None = None,
    measured: dict[str, Any] | None = None,
) -> str:
    header = "| | " + " | ".join(table.columns) + " |"
    lines = [
        f"## {table.name}{'' if budget.backbone == 'mlp' else f', {budget.backbone} backbone'}: "
        f"{table.title}",
        "",
        f"Backbone {_backbones(table, budget)}, {seeds} training seed(s)"
        + (
            ", camera policies (the tasks' cameras, no task state)"
            if budget.obs == "images"
            else ""
        )
        + "; a count cell: successes pooled over the seeds / episodes, Wilson 95 % interval (each "
        "seed's count: the json), then the paper's in parentheses.",
        "",
        *(
            [
                f"Measured on {', '.join(measured['ids'])} with ec2c-gym {measured['version']}, "
                f"{measured['date']}.",
                "",
            ]
            if measured
            else []
        ),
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
    lines += ["", expected_line(budget.expected_file(table))]
    if table.notes:
        lines += ["", f"Notes: {table.notes}"]
    took = f"Took {seconds / 60:.1f} min here (cached work counts nothing)"
    if work_seconds is not None and work_seconds > seconds + 1.0:
        took += f"; the runs that did this folder's work took {work_seconds / 60:.1f} min"
    lines += ["", took + "."]
    return "\n".join(lines) + "\n"


def _backbones(table: Table, budget: Budget) -> str:
    """The backbone line's name: ``budget``'s, or under :data:`RECIPE` what each task trained
    (its backbone, memory, kept estimate and recorder)."""
    if budget.backbone != RECIPE:
        return budget.backbone
    trained: dict[str, str] = {}
    for trial in table.trials():
        policy = trial.policy
        parts = [policy.backbone]
        if policy.memory:
            parts.append(f"memory {policy.memory} ({policy.memory_of})")
        if policy.kept:
            parts.append("kept estimate")
        if policy.demos.expert:
            parts.append("the expert's demonstrations")
        trained.setdefault(short_name(policy.demos.env_id), ", ".join(parts))
    listed = "; ".join(f"{env} {parts}" for env, parts in trained.items())
    return f"each task's recipe (docs/policies.md: {listed})"


def _previous(path: Path, settings: dict[str, Any]) -> dict[str, Any]:
    """The earlier record at ``path`` if it is of the same ``settings`` (seeds, backbone, obs,
    quick), else ``{}`` (also for one that cannot be read)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    same = isinstance(record, dict) and all(record.get(k) == v for k, v in settings.items())
    return record if same else {}


def _work_seconds(previous: dict[str, Any], seconds: float, worked: bool) -> float:
    """The seconds of every run that did work in this folder for this table and settings: the
    previous record's (its ``work_seconds``, or its ``seconds`` if it did work), plus this
    run's if it did any. A rerun from the cache so keeps the figure of the runs that did the
    work; a record that holds neither counts nothing."""
    try:
        if "work_seconds" in previous:
            earlier = float(previous["work_seconds"])
        elif any(previous.get("work_done", {}).values()):
            earlier = float(previous["seconds"])
        else:
            earlier = 0.0
    except (TypeError, ValueError, AttributeError, KeyError):
        earlier = 0.0
    return earlier + (seconds if worked else 0.0)


def _measured(previous: dict[str, Any], table: Table, worked: bool) -> dict[str, Any]:
    """What the record names its cells by: a rerun that only read the cache keeps the earlier
    record's (the cells were measured then); a run that did work, today's."""
    kept = previous.get("measured")
    if not worked and isinstance(kept, dict) and {"ids", "version", "date"} <= set(kept):
        return kept
    return measured_on(table)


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
    device: str = "auto",
) -> Result:
    """Runs study ``name`` (a key of :data:`STUDIES`); see the module doc. ``obs="images"``:
    camera policies on demonstrations recorded with the tasks' cameras
    (:class:`~ec2c_gym.studies.tables.Budget`); ``device``: where training and evaluation
    run (:data:`~ec2c_gym.torch_device.TORCH_DEVICES`).

    ``ray`` (``"local"`` or a cluster's address) does the work as Ray tasks first
    (:mod:`ec2c_gym.studies.distributed`); the table is then read from the cache as locally.

    Raises:
        ReproduceError: an unknown table, backbone or ``obs``, no expected outcome for the
            table under ``backbone``, ``seeds`` < 1, or a Ray that cannot be reached.
    """
    from ec2c_gym.policies.backbones import BACKBONES

    if name not in STUDIES:
        raise ReproduceError(f"table must be one of {', '.join(STUDIES)}, got {name!r}")
    if backbone not in (*BACKBONES, RECIPE):
        names = ", ".join((*BACKBONES, RECIPE))
        raise ReproduceError(f"backbone must be one of {names}, got {backbone!r}")
    check_int("seeds", seeds, 1, error=ReproduceError)
    if obs not in OBS_INPUTS:
        raise ReproduceError(f"obs must be one of {', '.join(OBS_INPUTS)}, got {obs!r}")
    try:
        device = resolve_device(device)
    except ValueError as exc:
        raise ReproduceError(str(exc)) from None
    if ray is not None:
        try:
            check(ray)
        except ClusterError as exc:
            raise ReproduceError(str(exc)) from None
    budget = Budget(backbone=backbone, quick=quick, obs=obs)
    tables = [STUDIES[name](budget).with_seed(s) for s in range(seeds)]
    expected = budget.expected_file(tables[0])
    if not expectations_path(expected).is_file():
        # The method: what a run should find is written down before it runs.
        raise ReproduceError(
            f"{name} with --policy {backbone} has no expected outcome: write "
            f"ec2c_gym/studies/expected/{expected}.md before the run"
        )
    out = Path(out)
    cache = Cache(out, progress=progress, device=device)
    t0 = time.perf_counter()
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
            numbers = _numbers(cell, per_seed)
            text = cell_text(numbers)
            row_texts.append(text)
            column = tables[0].columns[c]
            cells.append({"row": row.label, "column": column, "text": text, **numbers})
        texts.append(row_texts)
    worked = any(cache.timings.done.values())
    settings = {"seeds": seeds, "backbone": backbone, "obs": obs, "quick": quick}
    previous = _previous(out / f"{name}.json", settings)
    work_seconds = _work_seconds(previous, seconds, worked)
    ceiling_text = None if ceilings is None else ceiling_row(ceilings)
    measured = _measured(previous, tables[0], worked)
    markdown = _markdown(
        tables[0], texts, seeds, budget, seconds, ceiling_text, work_seconds, measured
    )
    (out / f"{name}.md").write_text(markdown)
    timing = {k: getattr(cache.timings, k) for k in ("record", "train", "evaluate")}
    record = {
        "table": name,
        **settings,
        "measured": measured,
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


def _json_ceilings(ceilings: Any) -> Ceilings | None:
    """A record's ceilings as :func:`table_ceilings` gives them (json keeps pairs as lists)."""
    if ceilings is None:
        return None
    return [
        {env: {k: None if v is None else (v[0], v[1]) for k, v in cells.items()}
         for env, cells in column.items()}
        for column in ceilings
    ]  # fmt: skip


def _record_cells(record: dict[str, Any], table: Table, path: Path) -> list[dict[str, Any]]:
    """The record's cells in the table's order (row by row), each with its text written anew."""
    by_place = {(c["row"], c["column"]): c for c in record["cells"]}
    places = [(row.label, column) for row in table.rows for column in table.columns]
    missing = [p for p in places if p not in by_place]
    if missing:
        raise ReproduceError(f"{path}: no cell {missing[0]} of {table.name}")
    cells = [by_place[p] for p in places]
    for cell in cells:
        cell["text"] = cell_text(cell)
    return cells


def render(record_path: str | Path, *, progress: bool = False) -> Result:
    """Writes a table's ``.md`` and ``.png`` again from its json record alone (``<table>.json``
    as :func:`reproduce` writes it, under any name), beside it: the same cells, in the current
    layout and with the study's newest expectation. A record without its ceilings gets them
    (:func:`table_ceilings` on ``ceilings.json`` beside it; a column at another setting runs its
    cells, kept under ``ceilings_cells/`` there) and keeps them.

    Raises:
        ReproduceError: a missing record, one of no study, or one whose cells are not its
            study's.
    """
    path = Path(record_path)
    if not path.is_file():
        raise ReproduceError(f"{path} does not exist: run `ec2c-gym reproduce` first")
    record = json.loads(path.read_text())
    name = record.get("table")
    if name not in STUDIES:
        raise ReproduceError(f"{path} is the record of no study (table {name!r})")
    budget = Budget(record["backbone"], record["quick"], record.get("obs", "state"))
    table = STUDIES[name](budget)
    cells = _record_cells(record, table, path)
    width = len(table.columns)
    texts = [[c["text"] for c in cells[i : i + width]] for i in range(0, len(cells), width)]
    folder = path.parent
    if "ceilings" in record:
        ceilings = _json_ceilings(record["ceilings"])
    else:
        ceilings = table_ceilings(table, folder, quick=budget.quick, progress=progress)
    ceiling_text = None if ceilings is None else ceiling_row(ceilings)
    seconds = float(record["seconds"])
    work = record.get("work_seconds")
    measured = record.get("measured")
    markdown = _markdown(
        table, texts, record["seeds"], budget, seconds, ceiling_text, work, measured
    )
    path.with_suffix(".md").write_text(markdown)
    record.update(cells=cells, ceilings=ceilings)
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(json.dumps(record, indent=1))
    partial.replace(path)
    plot(table, cells, path.with_suffix(".png"), ceilings)
    return Result(table, markdown, cells, seconds)


__all__ = ["STUDIES", "ReproduceError", "Result", "render", "reproduce"]
