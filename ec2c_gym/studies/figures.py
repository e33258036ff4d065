"""One figure per study: a sweep's rows against the swept value, a table's rows as bars.

Every point is a row's count pooled over the training seeds, out of the pooled episodes, with
the Wilson 95 % interval of that pooled count. Value cells (jerk, jumps) are not plotted.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ec2c_gym.chunking.report import wilson
from ec2c_gym.studies.tables import Table


def _pooled(cell: dict[str, Any]) -> tuple[float, float, float]:
    """The pooled rate and its interval's distances below and above it."""
    k, n = sum(cell["counts"]), sum(cell["episodes"])
    if n == 0:
        return math.nan, 0.0, 0.0
    low, high = wilson(k, n)
    p = k / n
    # Clamped: at k = 0 or k = n a bound can fall a rounding error past the rate.
    return p, max(0.0, p - low), max(0.0, high - p)


def plot(table: Table, cells: list[dict[str, Any]], path: Path) -> None:
    """Writes ``table``'s figure (``cells`` as :func:`~.reproduce.reproduce` records them)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_cols, n_rows = len(table.columns), len(table.rows)
    rows = [cells[r * n_cols : (r + 1) * n_cols] for r in range(n_rows)]
    counted = [c for c in range(n_cols) if "counts" in rows[0][c]]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(counted) + 2), 4))
    for r, row in enumerate(table.rows):
        points = [_pooled(rows[r][c]) for c in counted]
        rate = [p for p, _, _ in points]
        err = [[lo for _, lo, _ in points], [hi for _, _, hi in points]]
        if table.x_values:
            # Rows side by side around each value, so that their intervals do not hide each other.
            spread = 0.012 * (max(table.x_values) - min(table.x_values) or 1.0)
            x = [table.x_values[c] + (r - (n_rows - 1) / 2) * spread for c in counted]
            ax.errorbar(x, rate, yerr=err, marker="o", capsize=3, label=row.label)
        else:
            width = 0.8 / n_rows
            x = [i + (r - (n_rows - 1) / 2) * width for i in range(len(counted))]
            ax.bar(x, rate, width, yerr=err, capsize=2, label=row.label)
    if table.x_values:
        ax.set_xlabel(table.x_label)
    else:
        ax.set_xticks(range(len(counted)), [table.columns[c] for c in counted], fontsize=8)
    ax.set_ylabel("rate, pooled over seeds (Wilson 95 %)")
    ax.set_ylim(-0.02, 1.05)
    ax.set_title(table.name)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


__all__ = ["plot"]
