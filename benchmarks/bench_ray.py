"""Ray scaling on this machine: recording and evaluation throughput with 1 and 2 Ray workers.

In one run: ``--episodes`` PlugClear episodes recorded locally (no Ray), then on a local Ray
runtime of 1 CPU and of 2 CPUs (a fresh runtime each, started outside the timing); then an MLP
policy (trained here on a small recording unless ``--policy`` is given) evaluated on
``--eval-episodes`` held-out seeds the same three ways. Prints episodes per minute and the
2-vs-1 worker ratio of each, and how much of each recording this process spent writing (the
single writer); the datasets and summaries are checked equal to the local ones.

    python benchmarks/bench_ray.py [--episodes 32] [--eval-episodes 40] [--policy RUN]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--eval-episodes", type=int, default=40)
    parser.add_argument("--policy", type=Path, default=None)
    args = parser.parse_args()
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    import ray
    import torch

    torch.set_num_threads(1)
    from ec2c_gym.datasets.record import record
    from ec2c_gym.policies.evaluate import evaluate
    from ec2c_gym.policies.train import train

    env_id = "EC2C-PlugClear-v8"
    tmp = Path(tempfile.mkdtemp(prefix="bench_ray_"))
    policy = args.policy
    if policy is None:
        record(env_id, 10, tmp / "train_data", progress=False)
        train(tmp / "train_data", "EC2C", tmp / "run", steps=500, progress=False)
        policy = tmp / "run"
    rows = []
    for name, cpus in (("local, no Ray", None), ("Ray, 1 worker", 1), ("Ray, 2 workers", 2)):
        address = None
        if cpus is not None:
            ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
            address = "local"
        out = tmp / f"rec_{cpus}"
        t = time.perf_counter()
        summary = record(env_id, args.episodes, out, ray=address, progress=False)
        rec_s = time.perf_counter() - t
        print(
            f"{name}: writing {summary.write_seconds:.1f} s of the {summary.seconds:.1f} s "
            f"loop, merge {summary.merge_seconds:.2f} s"
        )
        ev_out = tmp / f"eval_{cpus}"
        ev_s = _timed(
            lambda ev_out=ev_out, address=address: evaluate(
                policy, episodes=args.eval_episodes, out=ev_out, ray=address, progress=False
            )
        )
        if cpus is not None:
            ray.shutdown()
        rows.append((name, 60 * args.episodes / rec_s, 60 * args.eval_episodes / ev_s))
        print(f"{name}: record {rows[-1][1]:.1f} ep/min, evaluate {rows[-1][2]:.1f} ep/min")
    same_data = all(
        (tmp / f"rec_{c}" / "meta" / "ec2c_episodes.jsonl").read_text()
        == (tmp / "rec_None" / "meta" / "ec2c_episodes.jsonl").read_text()
        for c in (1, 2)
    )

    def summary(c):
        s = json.loads((tmp / f"eval_{c}" / "eval.json").read_text())
        return {k: v for k, v in s.items() if k != "policy"}

    same_eval = summary(1) == summary(None) == summary(2)
    print()
    print(
        f"{env_id}, {args.episodes} recorded and {args.eval_episodes} evaluated episodes, "
        f"{os.cpu_count()} CPUs"
    )
    print("| run | record (ep/min) | evaluate (ep/min) |")
    print("|---|---|---|")
    for name, rec, ev in rows:
        print(f"| {name} | {rec:.1f} | {ev:.1f} |")
    print(
        f"2 vs 1 Ray workers: record x{rows[2][1] / rows[1][1]:.2f}, "
        f"evaluate x{rows[2][2] / rows[1][2]:.2f}; Ray 1 worker vs local: "
        f"record x{rows[1][1] / rows[0][1]:.2f}, evaluate x{rows[1][2] / rows[0][2]:.2f}"
    )
    print(f"episode metadata equal to local: {same_data}; evaluation equal to local: {same_eval}")


if __name__ == "__main__":
    main()
