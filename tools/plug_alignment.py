"""Where plug insertion fails: how far off the prongs are when they reach the faceplate.

    python tools/plug_alignment.py [--task PlugClear|PlugBlind] [--episodes 20]
                                     [--policy RUN ...] [--operators]

For each driver, through the chunked protocol the learned tables use (sync, 0.1 s latency), on
the held-out evaluation seeds: the lateral distance (mm) between the prong tips' centre and the
holes' centre, and the prongs' yaw against the holes (degrees, the prongs being symmetric), at
the first tick the tips come within 0.5 mm of the faceplate top after having been over the
holes (within 10 mm laterally, 2 mm or more above), and the lateral error at the last tick
they were that low (after whatever correction followed). Drivers: ``--policy`` training runs (their
``pretrained_model``; the env made with the checkpoint's observation keywords) and, with
``--operators``, the scripted operator planned on the true state and on the observation only
(the ceilings' two chunked columns). The insertion needs the tips within the 0.5 mm clearance
plus what the entry edge forgives (on v8, plus the prongs' 1 mm lead-in). Prints one line per
driver; ``--json`` writes every episode.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import gymnasium as gym
import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym.chunking.planner import ObservedStart, operator_chunk_runner
from ec2c_gym.envs.registry import PLUG_BLIND, PLUG_CLEAR
from ec2c_gym.operators import make_operator
from ec2c_gym.operators.observed import ObservationOnly
from ec2c_gym.policies.compare import Driver, checked, checkpoint, compare
from ec2c_gym.policies.compare import parser as driver_parser

#: The tips count as at the faceplate this close above its top (m).
AT_FACEPLATE_M = 0.0005
#: ... once they have been over the holes: this near laterally, at least this high (m).
OVER_M, ABOVE_M = 0.01, 0.002


def _errors(u: Any) -> tuple[float, float, float]:
    """The tips' height over the faceplate (m), lateral error (m) and yaw error (deg)."""
    tips = u.task.prong_tips(u.data)
    holes = np.asarray(u.record.hole_xyz).reshape(2, 3)
    height = float(tips[:, 2].max() - holes[0, 2])
    lateral = float(np.linalg.norm(tips[:, :2].mean(0) - holes[:, :2].mean(0)))
    a, b = tips[1, :2] - tips[0, :2], holes[1, :2] - holes[0, :2]
    yaw = np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))
    return height, lateral, float(abs((yaw + 90.0) % 180.0 - 90.0))


def episode(runner: Any, env: gym.Env, seed: int) -> dict[str, Any]:
    """One episode of ``runner`` on ``env``: its success and the errors at the faceplate."""
    row: dict[str, Any] = {"seed": seed}

    def on_step(*_: Any) -> None:
        height, lateral, yaw = _errors(env.unwrapped)
        if lateral < OVER_M and height > ABOVE_M:
            row.setdefault("armed", True)
        if row.get("armed") and height < AT_FACEPLATE_M:
            if "lateral_mm" not in row:
                row.update(lateral_mm=lateral * 1e3, yaw_deg=yaw)
            row["last_lateral_mm"] = lateral * 1e3

    row["success"] = bool(runner.run_episode(seed, on_step=on_step).success)
    row.pop("armed", None)
    return row


def _operator(env_id: str, observed: bool) -> Any:
    op = make_operator(env_id)
    return ObservationOnly(op) if observed else op


def drivers(env_id: str, policies: list[str], operators: bool) -> dict[str, Driver]:
    """Each driver's chunk runner and env, by name."""
    out = {run: checkpoint(run, "sync") for run in policies}
    if operators:
        for name, observed in (("operator, true state", False), ("operator, observed", True)):
            env = gym.make(env_id)
            start = ObservedStart() if observed else None
            runner, _ = operator_chunk_runner(
                env, partial(_operator, env_id, observed), "sync", 0.1, start=start
            )
            out[name] = (runner, env)
    return out


def summary(rows: list[dict[str, Any]]) -> str:
    """One line: insertions, then the errors' median and 75th percentile over the episodes
    that reached the faceplate, and the median lateral error of the inserted and the failed."""
    reached = [r for r in rows if "lateral_mm" in r]
    lat = np.array([r["lateral_mm"] for r in reached])
    yaw = np.array([r["yaw_deg"] for r in reached])
    ok = [r["lateral_mm"] for r in reached if r["success"]]
    bad = [r["lateral_mm"] for r in reached if not r["success"]]
    med = lambda v: f"{np.median(v):.2f}" if len(v) else "-"  # noqa: E731
    return (
        f"inserted {sum(r['success'] for r in rows)}/{len(rows)}, at the faceplate "
        f"{len(reached)}: lateral median {med(lat)} p75 "
        f"{np.percentile(lat, 75) if len(lat) else float('nan'):.2f} mm (inserted {med(ok)}, "
        f"failed {med(bad)}), within 0.7 mm {np.mean(lat < 0.7) if len(lat) else 0:.0%}; "
        f"yaw median {med(yaw)} deg; the failed episodes' last lateral error at the faceplate "
        f"{med([r['last_lateral_mm'] for r in reached if not r['success']])} mm"
    )


def main() -> None:
    parser = driver_parser(__doc__)
    parser.add_argument("--task", choices=("PlugClear", "PlugBlind"), default="PlugClear")
    args = parser.parse_args()
    env_id = PLUG_CLEAR if args.task == "PlugClear" else PLUG_BLIND
    checked(parser, args, env_id)
    compare(drivers(env_id, args.policy, args.operators), episode, summary, args)


if __name__ == "__main__":
    main()
