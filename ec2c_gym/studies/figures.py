"""One figure per study: a sweep's rows against the swept value, a table's rows as bars.

Every point is a row's count pooled over the training seeds, out of the pooled episodes, with
the Wilson 95 % interval of that pooled count. Value cells (jerk, jumps) are not plotted. With
the tasks' ceilings (:mod:`.ceiling_row`), a sweep's panel draws each of its tasks' observed
chunked ceilings against the swept value as a dashed grey line, so that a row is read against
what its inputs allow at each setting.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt

from ec2c_gym.chunking.report import wilson
from ec2c_gym.studies.ceiling_row import CLOSED, Ceilings
from ec2c_gym.studies.cells import short_name
from ec2c_gym.studies.tables import Table

#: One marker per task where a panel holds several tasks' ceilings.
_CEILING_MARKERS = ("_", "x", "+", "1", "2", "3", "4", "|")


def _pooled(cell: dict[str, Any]) -> tuple[float, float, float]:
    """The pooled rate and its interval's distances below and above it."""
    k, n = sum(cell["counts"]), sum(cell["episodes"])
    if n == 0:
        return math.nan, 0.0, 0.0
    low, high = wilson(k, n)
    p = k / n
    # Clamped: at k = 0 or k = n a bound can fall a rounding error past the rate.
    return p, max(0.0, p - low), max(0.0, high - p)


def plot(
    table: Table, cells: list[dict[str, Any]], path: Path, ceilings: Ceilings | None = None
) -> None:
    """Writes ``table``'s figure (``cells`` as :func:`~.reproduce.reproduce` records them): one
    panel per row group (:attr:`~.tables.Row.group`), side by side; a sweep's panels with the
    ``ceilings`` of their tasks where given."""
    matplotlib.use("Agg")  # here, not at import: importing leaves a session's backend alone
    n_cols = len(table.columns)
    rows = [cells[r * n_cols : (r + 1) * n_cols] for r in range(len(table.rows))]
    counted = [c for c in range(n_cols) if "counts" in rows[0][c]]
    groups = list(dict.fromkeys(row.group for row in table.rows))
    width = max(6.0, 0.9 * len(counted) + 2)
    fig, axes = plt.subplots(1, len(groups), figsize=(width * len(groups), 4), squeeze=False)
    for ax, group in zip(axes[0], groups, strict=True):
        members = [r for r, row in enumerate(table.rows) if row.group == group]
        for k, r in enumerate(members):
            cells_r = [rows[r][c] for c in counted]
            _plot_row(ax, table, table.rows[r].label, cells_r, counted, (k, len(members)))
        if ceilings is not None and table.x_values:
            tasks = dict.fromkeys(
                c.trial.policy.demos.env_id for r in members for c in table.rows[r].cells
            )
            _plot_ceilings(ax, table, ceilings, counted, list(tasks))
        if table.x_values:
            ax.set_xlabel(table.x_label)
        else:
            ax.set_xticks(range(len(counted)), [table.columns[c] for c in counted], fontsize=8)
        ax.set_ylabel("rate, pooled over seeds (Wilson 95 %)")
        ax.set_ylim(-0.02, 1.05)
        ax.set_title(f"{table.name}: {group}" if group else table.name)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plot_row(
    ax: Any, table: Table, label: str, cells: list[dict], counted: list[int], place: tuple
) -> None:
    """One row, ``place`` = (k, n): the k-th of the n in its panel; points against the swept
    value, else bars."""
    k, n = place
    points = [_pooled(c) for c in cells]
    rate = [p for p, _, _ in points]
    err = [[lo for _, lo, _ in points], [hi for _, _, hi in points]]
    if table.x_values:
        # Rows side by side around each value, so that their intervals do not hide each other.
        spread = 0.012 * (max(table.x_values) - min(table.x_values) or 1.0)
        x = [table.x_values[c] + (k - (n - 1) / 2) * spread for c in counted]
        ax.errorbar(x, rate, yerr=err, marker="o", capsize=3, label=label)
    else:
        width = 0.8 / n
        x = [i + (k - (n - 1) / 2) * width for i in range(len(counted))]
        ax.bar(x, rate, width, yerr=err, capsize=2, label=label)


def _plot_ceilings(
    ax: Any, table: Table, ceilings: Ceilings, counted: list[int], tasks: list[str]
) -> None:
    """Each task's observed chunked ceilings (every mode its rows use) against the swept value,
    dashed grey, a marker per task; a column without the cell leaves a gap."""
    x = [table.x_values[c] for c in counted]
    for i, env_id in enumerate(tasks):
        cells = [ceilings[c].get(env_id, {}) for c in counted]
        for mode in dict.fromkeys(m for cell in cells for m in cell if m != CLOSED):
            counts = [cell.get(mode) for cell in cells]
            if all(v is None for v in counts):
                continue
            rate = [math.nan if v is None or v[1] == 0 else v[0] / v[1] for v in counts]
            name = f"{short_name(env_id)} " if len(tasks) > 1 else ""
            marker = _CEILING_MARKERS[i % len(_CEILING_MARKERS)]
            label = f"{name}ceiling: observed, chunked {mode}"
            ax.plot(x, rate, linestyle="--", color="0.5", marker=marker, label=label)


__all__ = ["plot"]
