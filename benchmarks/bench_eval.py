"""Evaluation's speed, one env at a time against the vector env with batched inference.

For each backbone (the MLP and the flow policy by default), a checkpoint trained briefly on a
recording (the speed does not depend on how well it was trained) is evaluated on the same
held-out seeds by ``evaluate`` serially and with ``num_envs=N`` (one batched policy call a tick
for the rows that need an inference), in one run on one torch thread. It prints episodes per
minute, their ratio, the success counts and how many episode reports are bit-identical
(the network's batched float32 arithmetic rounds differently in its last bits, so a contact
episode can drift apart).

    python benchmarks/bench_eval.py --dataset data/plugclear [--episodes 48] [--num-envs 8]
        [--obs images]

``--obs images`` trains camera policies on a recording made with ``--cameras``: the vector env
then renders every row that a step asks for, one scene at a time.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

import torch

#: Training steps of the timed checkpoints: enough for a policy that acts, not for a good one.
STEPS = {"mlp": 2000, "flow": 1000, "diffusion": 500, "act": 1000}


def _time(run: Path, episodes: int, num_envs: int):
    from ec2c_gym.policies.evaluate import evaluate

    t = time.perf_counter()
    summary = evaluate(run, episodes=episodes, num_envs=num_envs, progress=False, device="cpu")
    return summary, time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset", type=Path, required=True, help="a recording")
    parser.add_argument("--obs", default="state", choices=("state", "images"))
    parser.add_argument("--episodes", type=int, default=48)
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--only", default="mlp,flow", help="comma-separated backbones")
    args = parser.parse_args()
    from ec2c_gym.policies.train import train

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        for backbone in args.only.split(","):
            run = Path(tmp) / backbone
            steps = STEPS[backbone]
            train(args.dataset, "EC2C", run, policy=backbone, steps=steps, obs=args.obs,
                  progress=False)  # fmt: skip
            serial, t1 = _time(run, args.episodes, 1)
            batched, tn = _time(run, args.episodes, args.num_envs)
            pairs = zip(asdict(serial)["reports"], asdict(batched)["reports"], strict=True)
            same = sum(a == b for a, b in pairs)
            print(
                f"{backbone} ({steps} steps, obs {args.obs}): "
                f"serial {60 * args.episodes / t1:.0f} episodes/min, "
                f"num_envs {args.num_envs} {60 * args.episodes / tn:.0f} episodes/min, "
                f"ratio {t1 / tn:.2f}; success {serial.success} and {batched.success}; "
                f"{same}/{args.episodes} reports identical"
            )


if __name__ == "__main__":
    main()
