"""A DAgger run's record of each round and its table (``dagger.md``).

:func:`round_record` sums a round from its episodes' sidecar lines (``meta["dagger"]``, written
by :mod:`.dagger_episode`) and its training; :func:`markdown` writes the table of a run's state
(``dagger.json``): per round, beta, the episodes and their seeds, the executed rollouts'
successes with their Wilson 95 % interval, the share of chunks the expert ran, the distance
between the policy's and the expert's commanded TCP positions (mm, over the rows that run; the
policy is the one that rolled the round out), the retrained policy's best validation loss and
the minutes spent rolling out (with the merge) and training.
"""

from __future__ import annotations

import datetime as dt
import importlib.metadata
import math
from typing import Any

from ec2c_gym.chunking.report import wilson


def round_record(
    r: int,
    beta: float,
    meta: list[dict[str, Any]],
    training: dict[str, Any],
    rollout_s: float,
    train_s: float,
) -> dict[str, Any]:
    """Round ``r``'s record from its episodes' sidecar lines ``meta``."""
    chunks = sum(m["dagger"]["chunks"] for m in meta)
    weighted = [m["dagger"]["agreement_mm"] * m["dagger"]["chunks"] for m in meta]
    return {
        "round": r,
        "beta": beta,
        "episodes": len(meta),
        "seeds": [min(m["seed"] for m in meta), max(m["seed"] for m in meta)],
        "success": sum(bool(m["success"]) for m in meta),
        "chunks": chunks,
        "expert_chunks": sum(m["dagger"]["expert_chunks"] for m in meta),
        "agreement_mm": sum(weighted) / chunks if chunks else math.nan,
        "rolled_out_by": meta[0]["dagger"]["policy"],
        "training": training,
        "rollout_s": rollout_s,
        "train_s": train_s,
        "measured": {
            "version": importlib.metadata.version("ec2c-gym"),
            "date": dt.date.today().isoformat(),
        },
    }


def _row(rec: dict[str, Any]) -> str:
    k, n = rec["success"], rec["episodes"]
    low, high = wilson(k, n)
    share = rec["expert_chunks"] / rec["chunks"] if rec["chunks"] else math.nan
    lo, hi = rec["seeds"]
    return (
        f"| {rec['round']} | {rec['beta']:.3g} | {n} ({lo}-{hi}) | {k}/{n} [{low:.2f}, "
        f"{high:.2f}] | {share:.2f} | {rec['agreement_mm']:.1f} | "
        f"{rec['training']['best_val_loss']:.4g} | {rec['rollout_s'] / 60:.1f} + "
        f"{rec['train_s'] / 60:.1f} |"
    )


def markdown(state: dict[str, Any]) -> str:
    """The table of a DAgger run's state (its settings and the rounds done)."""
    s = state["settings"]
    lines = [
        f"## DAgger: {s['policy']} on {s['env_id']}",
        "",
        f"{s['episodes']} episodes a round in {s['mode']} at {s['latency']:g} s latency, "
        f"beta_i = {s['beta']:g}^i; the expert: the task's scripted operator through the "
        "observation only, planning on ObservedStart (the observed chunked ceiling).",
        "",
        "| round | beta | episodes (seeds) | executed success | expert chunks | "
        "policy-expert distance (mm) | validation loss | minutes (rollouts + training) |",
        "|---|---|---|---|---|---|---|---|",
        *(_row(rec) for rec in state["rounds"]),
        "",
        "Executed success: the mixture's rollouts; the distance: of the policy that rolled the "
        "round out (the previous round's) from the expert, over the chunk rows that run.",
    ]
    if state["rounds"]:
        m = state["rounds"][-1]["measured"]
        lines += ["", f"Measured with ec2c-gym {m['version']}, {m['date']}."]
    return "\n".join(lines) + "\n"


__all__ = ["markdown", "round_record"]
