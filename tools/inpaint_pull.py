"""How far an inpainting policy's committed prefix pulls its free steps off its own plan.

    python tools/inpaint_pull.py RUN [--episodes 20] [--latencies 0.1,0.2,0.3,0.4]

RUN is a training run trained with committed prefixes (``train --inpaint``). It runs in
``inpaint`` mode at each latency on the held-out evaluation seeds of its task, and every
inference is made twice on the same observation: with the executor's committed prefix (the
chunk that runs) and with nothing committed (k = 0: the policy's own plan from this
observation, what naive async would execute). Per latency it prints the successes, the mean
committed length k (model steps), and the medians over the inferences of the TCP distance (mm)
between the two chunks at the prefix's last step (how far the old plan has drifted from the new
one), at the first free step and 15 steps later (whether the free steps rejoin the policy's own
plan), and the largest gripper-command difference over the free steps (mm). The prefix's last
step is the committed one (the executor's, not the rows the policy regenerates). A sampling
policy (diffusion, flow) draws fresh noise for the second call, so its distances include its
sampling scatter and its episodes differ from a plain evaluation's.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym.chunking.report import EVAL_SEED_START
from ec2c_gym.cluster import one_thread
from ec2c_gym.policies.checkpoint import CheckpointPolicy
from ec2c_gym.policies.evaluate import checkpoint_runner
from ec2c_gym.policies.spec import run_spec

#: How many model steps past the first free one the second distance is taken.
LATER_STEPS = 15


class PulledPolicy:
    """A checkpoint that, on every inference with a committed prefix, also asks for its own
    plan and logs the distances (see the module doc)."""

    def __init__(self, inner: CheckpointPolicy) -> None:
        self.inner = inner
        self.log: list[dict[str, float]] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def __call__(self, obs: Any, prefix: Any = None, mask: Any = None) -> np.ndarray:
        chunk = self.inner(obs, prefix=prefix, mask=mask)
        k = 0 if mask is None else int(np.sum(mask))
        if k:
            # Nothing committed, as the runner asks outside inpainting: the current command
            # repeated (the observation's last; the first committed row where it has none).
            current = np.asarray(obs["command"])[-1] if "command" in obs else prefix[0]
            free = np.zeros_like(mask)
            own = self.inner(obs, prefix=np.tile(current, (len(mask), 1)), mask=free)
            later = min(k + LATER_STEPS, len(chunk) - 1)
            mm = lambda a, b: float(np.linalg.norm(a[:3] - b[:3]) * 1e3)  # noqa: E731
            self.log.append(
                {
                    "k": k,
                    "prefix_end_mm": mm(prefix[k - 1], own[k - 1]),
                    "first_free_mm": mm(chunk[k], own[k]),
                    "later_mm": mm(chunk[later], own[later]),
                    "gripper_mm": float(np.abs(chunk[k:, -1] - own[k:, -1]).max() * 1e3),
                }
            )
        return chunk


def at_latency(run: Path, latency: float, episodes: int) -> dict[str, float]:
    """One latency's row: successes and the logged distances' summary."""
    policy = PulledPolicy(CheckpointPolicy(run / "pretrained_model"))
    env, runner = checkpoint_runner(policy, "inpaint", latency)
    seeds = range(EVAL_SEED_START, EVAL_SEED_START + episodes)
    success = sum(runner.run_episode(s).success for s in seeds)
    env.close()
    row = {"latency_s": latency, "success": success, "episodes": episodes}
    if policy.log:
        row["k"] = float(np.mean([e["k"] for e in policy.log]))
        for key in ("prefix_end_mm", "first_free_mm", "later_mm", "gripper_mm"):
            row[key] = float(np.median([e[key] for e in policy.log]))
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--latencies", default="0.1,0.2,0.3,0.4")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    try:
        latencies = [float(x) for x in args.latencies.split(",")]
    except ValueError:
        parser.error(f"--latencies must be comma-separated seconds, got {args.latencies!r}")
    if args.episodes < 1 or any(not 0 < x < 1 for x in latencies):
        parser.error("give --episodes >= 1 and latencies in (0, 1) s")
    try:
        run_spec(args.run)
    except ValueError as exc:
        parser.error(str(exc))
    one_thread()
    rows = []
    for latency in latencies:
        rows.append(at_latency(args.run, latency, args.episodes))
        print(" ".join(f"{k} {v:.3g}" for k, v in rows[-1].items()), flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
