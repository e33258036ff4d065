"""The tasks' ceilings under a learned table (DESIGN's rule: every learned table beside them).

:func:`table_ceilings` gives, per column of a table and per task in it, the observation-only
operator's (successes, episodes) at 60 Hz (key :data:`CLOSED`) and through each chunked mode
the column's rows use (keys ``"sync"``, ``"inpaint"``, ...; a task's first row in a mode sets
its setting), at the column's setting; None where ``<out>/ceilings.json`` (``reproduce
ceilings``) does not exist. A cell is the ceilings table's where the column's evaluation runs
the id at its defaults (and, chunked, at the table's latency) and that table is of this
:data:`~.ceilings.REVISION`; otherwise :func:`~.ceilings.ceiling_at` runs it on the same
held-out seeds (a sweep's column, or a stale table's cell, said on stderr; ``quick``: its quick
episodes). :func:`ceiling_row` writes them as the table's last markdown row;
:func:`~.figures.plot` draws a sweep's chunked ones. A ``ceilings.json`` that is not a ceilings
table raises :class:`~.ceilings.CeilingsError`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from ec2c_gym.studies.ceilings import (
    COLUMNS,
    LATENCY_S,
    QUICK_EPISODES,
    REVISION,
    CeilingsError,
    ceiling_at,
)
from ec2c_gym.studies.cells import short_name
from ec2c_gym.studies.tables import Table, changed_kwargs

#: Per column: task id -> {CLOSED or a chunked mode: (successes, episodes), or None where the
#: ceilings table lacks the cell}, tasks and modes in row order.
Ceilings = list[dict[str, dict[str, tuple[int, int] | None]]]

#: The key of the observed operator's closed-loop cell.
CLOSED = "60 Hz"


def _read(path: Path) -> tuple[dict[tuple[str, str], tuple[int, int]], int, Any]:
    """The ceilings table's cells by (id, column), its episodes a cell and its revision."""
    record = json.loads(path.read_text())
    try:
        found = {
            (c["row"], c["column"]): (c["counts"][0], c["episodes"][0]) for c in record["cells"]
        }
        return found, record["episodes"], record.get("revision")
    except (KeyError, IndexError, TypeError) as exc:
        raise CeilingsError(
            f"{path} is not a ceilings table (no {exc}): run `ec2c-gym reproduce ceilings`"
        ) from None


def table_ceilings(
    table: Table, out: Path, *, quick: bool = False, progress: bool = False
) -> Ceilings | None:
    """The ceilings of ``table``'s columns (see the module docstring)."""
    path = out / "ceilings.json"
    if not path.is_file():
        return None
    found, episodes, revision = _read(path)
    current = revision == REVISION
    if not current:
        print(
            f"{path}: ceilings revision {revision}, not {REVISION}: {table.name}'s ceiling "
            "cells run here (`reproduce ceilings` reruns the table)",
            file=sys.stderr,
        )
    episodes = QUICK_EPISODES if quick else episodes

    def cell(trial: Any, label: str) -> tuple[int, int] | None:
        env_id = trial.policy.demos.env_id
        kwargs = changed_kwargs(env_id, trial.eval_kwargs)
        default = not kwargs and (COLUMNS[label].mode is None or trial.latency == LATENCY_S)
        if default and current:
            return found.get((env_id, label))
        if progress:
            print(f"[{table.name} ceiling] {env_id} {label} {kwargs} {trial.latency:g} s")
        return ceiling_at(out, env_id, label, episodes, kwargs, trial.latency)

    columns: Ceilings = []
    for c in range(len(table.columns)):
        tasks: dict[str, dict[str, tuple[int, int] | None]] = {}
        for row in table.rows:
            trial = row.cells[c].trial
            env_id = trial.policy.demos.env_id
            if env_id not in tasks:  # one 60 Hz cell per task and column
                tasks[env_id] = {CLOSED: cell(trial, "observed 60 Hz")}
            if trial.mode not in tasks[env_id] and f"observed chunked {trial.mode}" in COLUMNS:
                tasks[env_id][trial.mode] = cell(trial, f"observed chunked {trial.mode}")
        columns.append(tasks)
    return columns


def _text(counts: tuple[int, int] | None) -> str:
    return "-" if counts is None else f"{counts[0]}/{counts[1]}"


def ceiling_row(ceilings: Ceilings) -> str:
    """The markdown row: per column ``60 Hz · chunked``, the mode named where a task has
    several and the task where a column holds several."""
    shown = []
    for tasks in ceilings:
        parts = []
        for env_id, cells in tasks.items():
            chunked = {m: _text(v) for m, v in cells.items() if m != CLOSED and v is not None}
            if len(chunked) == 1:
                text = f"{_text(cells[CLOSED])} · {next(iter(chunked.values()))}"
            else:
                text = " · ".join([_text(cells[CLOSED]), *(f"{m} {v}" for m, v in chunked.items())])
            parts.append(text if len(tasks) == 1 else f"{short_name(env_id)} {text}")
        shown.append("; ".join(parts))
    label = "ceiling (observed operator: 60 Hz · chunked, the column's modes and setting)"
    return f"| {label} | " + " | ".join(shown) + " |"


__all__ = ["CLOSED", "Ceilings", "ceiling_row", "table_ceilings"]
