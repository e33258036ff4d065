"""Where learned throws go: the cube's release and where it comes down against the bin.

    python tools/toss_landing.py [--episodes 20] [--policy RUN ...] [--operators] [--json F]

For each driver, on Toss's held-out evaluation seeds: the release (the first tick after the
grasp with neither finger touching the cube, the cube off the table), the cube's speed and its
flight direction's elevation there, and the landing point (the cube's x, y when, having
risen above the bin rim's height after the release, it first comes back down through it;
a cube that never rises above the rim has none) against the bin's centre, split into
range (along the line from the base to the bin: + long) and lateral error. Drivers:
``--policy`` training runs, executed in the mode the tables use for them (``inpaint`` for a
run trained with prefixes, else ``naive_async``; 0.1 s), and with ``--operators`` the scripted
operator on the true state at 60 Hz and the observation-only one through the chunked protocol
in both modes. The bin's inner half-width is 0.11 m; a landing farther off in either direction
is outside it. Prints one line per driver; ``--json`` writes every episode.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import gymnasium as gym
import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym.chunking.planner import ObservedStart, operator_chunk_runner
from ec2c_gym.chunking.runner import ChunkRunner
from ec2c_gym.envs.episode import run_episode
from ec2c_gym.envs.registry import TOSS
from ec2c_gym.operators import make_operator
from ec2c_gym.operators.observed import ObservationOnly
from ec2c_gym.policies.compare import Driver, checked, checkpoint, compare
from ec2c_gym.policies.compare import parser as driver_parser
from ec2c_gym.policies.spec import run_spec
from ec2c_gym.tasks.toss import BIN_RIM_Z, CUBE_HALF

#: The cube counts as off the table this far above its resting height (m).
OFF_TABLE_M = 0.02


class Watch:
    """Follows one episode's cube: the release and the landing (see the module doc)."""

    def __init__(self, env: gym.Env) -> None:
        self.u = env.unwrapped
        self.row: dict[str, Any] = {}
        self.held = self.over_rim = False

    def tick(self) -> None:
        u, row = self.u, self.row
        pos, vel = u.task.cube_position(u.data), u.task.cube_velocity(u.data)[:3]
        touching = bool(np.any(u.data.sensordata[u.task.touch] > 0))
        self.held |= touching and pos[2] > CUBE_HALF + OFF_TABLE_M
        if self.held and not touching and "speed" not in row and pos[2] > CUBE_HALF + OFF_TABLE_M:
            row["speed"] = float(np.linalg.norm(vel))
            row["elevation_deg"] = float(np.degrees(np.arctan2(vel[2], np.hypot(*vel[:2]))))
        self.over_rim |= "speed" in row and pos[2] > BIN_RIM_Z
        if self.over_rim and "range_m" not in row and pos[2] < BIN_RIM_Z and vel[2] < 0:
            centre = u.task.bin_centre(u.record)[:2]
            along = centre / np.linalg.norm(centre)
            off = pos[:2] - centre
            row["range_m"] = float(off @ along)
            row["lateral_m"] = float(off @ np.array([-along[1], along[0]]))


def episode(drive: Any, env: gym.Env, seed: int) -> dict[str, Any]:
    """One episode of ``drive`` (a chunk runner, or an operator at 60 Hz): its success, the
    release and the landing (where they happened)."""
    watch = Watch(env)
    if isinstance(drive, ChunkRunner):
        out: Any = drive.run_episode(seed, on_step=lambda *_: watch.tick())
    else:
        out = run_episode(env, drive, seed, on_step=lambda *_: watch.tick())
    return {"seed": seed, "success": bool(out.success), **watch.row}


def _operator(observed: bool) -> Any:
    op = make_operator(TOSS)
    return ObservationOnly(op) if observed else op


def drivers(policies: list[str], operators: bool) -> dict[str, Driver]:
    """Each driver (a chunk runner or an operator) and its env, by name."""
    out = {}
    for run in policies:
        mode = "inpaint" if run_spec(run).inpaint_k_max > 0 else "naive_async"
        out[f"{run} ({mode})"] = checkpoint(run, mode)
    if operators:
        out["operator, true state, 60 Hz"] = (_operator(False), gym.make(TOSS))
        for mode in ("sync", "inpaint"):
            env = gym.make(TOSS)
            runner, _ = operator_chunk_runner(
                env, partial(_operator, True), mode, 0.1, start=ObservedStart()
            )
            out[f"operator, observed, chunked {mode}"] = (runner, env)
    return out


def summary(rows: list[dict[str, Any]]) -> str:
    """One line: landings and releases, then the release and the landing error over the
    episodes whose cube rose over the rim and came down."""
    thrown = [r for r in rows if "range_m" in r]
    released = sum("speed" in r for r in rows)
    rng = np.array([r["range_m"] for r in thrown]) * 100
    lat = np.array([r["lateral_m"] for r in thrown]) * 100
    speed = np.array([r["speed"] for r in thrown])
    elev = np.array([r["elevation_deg"] for r in thrown])
    head = f"landed {sum(r['success'] for r in rows)}/{len(rows)}, released {released}"
    if not thrown:
        return f"{head}, none over the rim"
    return (
        f"{head}, over the rim and down {len(thrown)}: range "
        f"error {rng.mean():+.1f} +- {rng.std():.1f} cm, lateral {lat.mean():+.1f} +- "
        f"{lat.std():.1f} cm; release {speed.mean():.2f} +- {speed.std():.2f} m/s at "
        f"{elev.mean():.0f} +- {elev.std():.0f} deg"
    )


def main() -> None:
    parser = driver_parser(__doc__)
    args = parser.parse_args()
    checked(parser, args, TOSS)
    compare(drivers(args.policy, args.operators), episode, summary, args)


if __name__ == "__main__":
    main()
