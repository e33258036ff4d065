"""The tasks' ceilings under a learned table (DESIGN's rule: every learned table beside them).

:func:`table_ceilings` gives, per column of a table and per task in it, the observation-only
operator's successes (``"k/n"``) at 60 Hz (key ``"60 Hz"``) and through each chunked mode the
column's rows use (keys ``"sync"``, ``"inpaint"``, ...), at the column's setting; None where
``<out>/ceilings.json`` (``reproduce ceilings``) does not exist. A cell is the ceilings table's
where the column's evaluation runs the id at its defaults (and, chunked, at the table's
latency) and that table is of this :data:`~.ceilings.REVISION`; otherwise
:func:`~.ceilings.ceiling_at` runs it on the same held-out seeds (a sweep's column, or a stale
table's cell; ``quick``: its quick episodes). :func:`ceiling_row` writes them as the table's
last markdown row; :func:`~.figures.plot` draws a sweep's chunked ones beside its rows.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ec2c_gym.studies.ceilings import COLUMNS, LATENCY_S, QUICK_EPISODES, REVISION, ceiling_at
from ec2c_gym.studies.cells import short_name
from ec2c_gym.studies.tables import Table, changed_kwargs

#: Per column: task id -> {"60 Hz" or a chunked mode: "k/n"}, tasks and modes in row order.
Ceilings = list[dict[str, dict[str, str]]]

#: The key of the observed operator's closed-loop cell.
CLOSED = "60 Hz"


def table_ceilings(
    table: Table, out: Path, *, quick: bool = False, progress: bool = False
) -> Ceilings | None:
    """The ceilings of ``table``'s columns (see the module docstring)."""
    path = out / "ceilings.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    # A table of another planner revision is not read: its cells run again at this one's.
    current = record.get("revision") == REVISION
    found = {(c["row"], c["column"]): c["text"].split(" ")[0] for c in record["cells"]}
    episodes = QUICK_EPISODES if quick else record["episodes"]

    def cell(trial: Any, label: str) -> str | None:
        env_id = trial.policy.demos.env_id
        if label not in COLUMNS:
            return None
        kwargs = changed_kwargs(env_id, trial.eval_kwargs)
        default = not kwargs and (COLUMNS[label].mode is None or trial.latency == LATENCY_S)
        if default and current:
            return found.get((env_id, label))
        if progress:
            print(f"[{table.name} ceiling] {env_id} {label} {kwargs} {trial.latency:g} s")
        return ceiling_at(out, env_id, label, episodes, kwargs, trial.latency)

    columns: Ceilings = []
    for c in range(len(table.columns)):
        tasks: dict[str, dict[str, str]] = {}
        for row in table.rows:
            trial = row.cells[c].trial
            env_id = trial.policy.demos.env_id
            if env_id not in tasks:  # one 60 Hz cell per task and column
                tasks[env_id] = {CLOSED: cell(trial, "observed 60 Hz") or "-"}
            if trial.mode not in tasks[env_id]:
                text = cell(trial, f"observed chunked {trial.mode}")
                if text is not None:
                    tasks[env_id][trial.mode] = text
        columns.append(tasks)
    return columns


def ceiling_row(ceilings: Ceilings) -> str:
    """The markdown row: per column ``60 Hz · chunked``, the mode named where a task has
    several and the task where a column holds several."""
    shown = []
    for tasks in ceilings:
        parts = []
        for env_id, cells in tasks.items():
            chunked = {m: v for m, v in cells.items() if m != CLOSED}
            if len(chunked) == 1:
                text = f"{cells[CLOSED]} · {next(iter(chunked.values()))}"
            else:
                text = " · ".join([cells[CLOSED], *(f"{m} {v}" for m, v in chunked.items())])
            parts.append(text if len(tasks) == 1 else f"{short_name(env_id)} {text}")
        shown.append("; ".join(parts))
    label = "ceiling (observed operator: 60 Hz · chunked, the column's modes and setting)"
    return f"| {label} | " + " | ".join(shown) + " |"


__all__ = ["CLOSED", "Ceilings", "ceiling_row", "table_ceilings"]
