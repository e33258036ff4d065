"""Recording throughput: episodes per minute, state-only and with one camera, on 1 and 2 workers,
and state-only on the vector env (``num_envs``, one process).

    python benchmarks/bench_record.py [--env EC2C-PlugClear-v8] [--episodes 12] [--camera wrist]
        [--workers 1 2] [--num-envs 4]

Each configuration records ``--episodes`` successful episodes with the human operator model into
a fresh temporary LeRobot dataset (end to end: simulation, rendering, LeRobot writing and video
encoding, the final merge) and prints a table. Needs ``ec2c-gym[lerobot]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="EC2C-PlugClear-v8")
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--camera", default="wrist")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--num-envs", type=int, nargs="*", default=[4])
    args = parser.parse_args()

    import torch

    from ec2c_gym.datasets import record

    torch.set_num_threads(1)
    rows = []
    configs = [((), w, 1) for w in args.workers] + [((), 1, n) for n in args.num_envs]
    configs += [((args.camera,), w, 1) for w in args.workers]
    for cameras, workers, num_envs in configs:
        with tempfile.TemporaryDirectory() as tmp:
            s = record(
                args.env,
                args.episodes,
                Path(tmp) / "ds",
                workers=workers,
                num_envs=num_envs,
                cameras=cameras,
                progress=False,
            )
        label = "state only" if not cameras else f"camera {cameras[0]} 96x96"
        if num_envs > 1:
            label += f", {num_envs} envs"
        rows.append((label, workers, s.new_episodes, s.tried, s.seconds, s.episodes_per_minute))
        print(f"done: {label}, {workers} worker(s)", flush=True)
    print(f"\n{args.env}, {os.cpu_count()} CPUs, human operator model on")
    print(
        f"{'recording':22s} {'workers':>7s} {'episodes':>8s} {'tried':>5s} {'s':>7s} {'ep/min':>7s}"
    )
    for label, workers, n, tried, seconds, epm in rows:
        print(f"{label:22s} {workers:7d} {n:8d} {tried:5d} {seconds:7.1f} {epm:7.1f}")


if __name__ == "__main__":
    main()
