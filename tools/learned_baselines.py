"""Train and evaluate the learned-policy baselines, one table.

For each (task, backbone, I/O) cell: record the demonstrations once (``ec2c-gym record``'s
function, cached by folder), train with ``ec2c-gym train``'s defaults (cached: a finished run is
not retrained) and evaluate on held-out seeds (``ec2c-gym eval``'s function) in the listed
executor modes (cached too: ``--reeval`` evaluates again). Prints a markdown table and writes
it with every summary as JSON.

Expected outcome, written before the first run: the MLP and ACT learn to grasp on PlugClear but
rarely insert (millimetre lateral precision from 100 demonstrations); on ConveyorSort, whose
belt the policy must track, EC2C >= E2C in sort rate, with inpainting smoother (lower max jerk)
than naive async.

    python tools/learned_baselines.py --out runs/baselines            # the full matrix
    python tools/learned_baselines.py --out /tmp/b --quick             # minutes, for tests
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

PLUG, CONVEYOR = "EC2C-PlugClear-v8", "EC2C-ConveyorSort-v7"

#: (env, demonstrations, T_obs, [(backbone, io, inpaint, modes)]).
MATRIX = [
    (
        PLUG,
        100,
        1,
        [
            ("mlp", "EC2C", False, ["sync"]),
            ("mlp", "E2C", False, ["sync"]),
            ("act", "EC2C", False, ["sync"]),
            ("act", "E2C", False, ["sync"]),
            ("diffusion", "EC2C", True, ["sync"]),
        ],
    ),
    (
        CONVEYOR,
        150,
        9,
        [
            ("mlp", "EC2C", True, ["inpaint", "sync"]),
            ("mlp", "E2C", False, ["naive_async", "sync"]),
            ("act", "EC2C", False, ["naive_async", "sync"]),
            ("act", "E2C", False, ["naive_async", "sync"]),
            ("diffusion", "EC2C", True, ["inpaint", "sync"]),
        ],
    ),
]


def _row(env_id, backbone, io, inpaint, t_obs, mode, cached: Path) -> str:
    """A table row from a cached ``eval.json``."""
    from ec2c_gym.policies.evaluate import Rate

    s = json.loads(cached.read_text())

    def rate(r):
        return str(Rate(**r))

    stages = ", ".join(f"{k} {rate(v)}" for k, v in s["stages"].items())
    return (
        f"| {env_id} | {backbone} | {io}{' +inpaint' if inpaint else ''} | {t_obs} | {mode} | "
        f"{rate(s['success'])} | {stages} | {s['jerk']:.0f} | {s['jerk_max']:.0f} | "
        f"{s['switch_jump_mm']:.1f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=50, help="evaluation episodes per cell")
    parser.add_argument("--quick", action="store_true", help="tiny data, steps and episodes")
    parser.add_argument("--latency", type=float, default=0.1, help="inference latency (s)")
    parser.add_argument("--env", default=None, help="only this env's cells")
    parser.add_argument("--reeval", action="store_true", help="evaluate again, ignoring caches")
    args = parser.parse_args()

    import torch

    # One thread: evaluating without training first (--reeval) would otherwise run torch on
    # two, many times slower beside any other process on this 2-core machine.
    torch.set_num_threads(1)
    from ec2c_gym.datasets.record import record
    from ec2c_gym.policies.evaluate import evaluate
    from ec2c_gym.policies.train import train

    rows, summaries = [], []
    for env_id, n_demos, t_obs, cells in MATRIX:
        if args.env is not None and env_id != args.env:
            continue
        n = 3 if args.quick else n_demos
        data = args.out / "data" / env_id
        t = time.perf_counter()
        record(env_id, n, data, workers=1, resume=data.exists(), progress=not args.quick)
        print(f"{env_id}: {n} demonstrations ready in {time.perf_counter() - t:.0f} s")
        for backbone, io, inpaint, modes in cells[:2] if args.quick else cells:
            name = f"{env_id}-{backbone}-{io}" + ("-inpaint" if inpaint else "")
            run = args.out / "runs" / name
            if not (run / "pretrained_model").is_dir():
                result = train(
                    data,
                    io,
                    run,
                    policy=backbone,
                    obs_history=t_obs,
                    inpaint=inpaint,
                    steps=20 if args.quick else None,
                    eval_every=10 if args.quick else 250,
                    progress=not args.quick,
                )
                print(f"{name}: trained {result.steps} steps in {result.seconds:.0f} s")
            for mode in modes:
                cached = run / f"eval_{mode}" / "eval.json"
                if args.reeval or not cached.is_file():
                    evaluate(
                        run,
                        episodes=2 if args.quick else args.episodes,
                        mode=mode,
                        latency=args.latency,
                        out=cached.parent,
                        progress=not args.quick,
                    )
                rows.append(_row(env_id, backbone, io, inpaint, t_obs, mode, cached))
                settings = json.loads((run / "train_settings.json").read_text())
                summary = json.loads(cached.read_text())
                summaries.append(
                    {"cell": name, "mode": mode, "train": settings, "summary": summary}
                )
    table = "\n".join(
        [
            "| env | backbone | I/O | T_obs | mode | success [95 % CI] | stages | jerk | "
            "max jerk | switch jump (mm) |",
            "|---|---|---|---|---|---|---|---|---|---|",
            *rows,
        ]
    )
    print(table)
    stem = "baselines" if args.env is None else f"baselines-{args.env}"
    (args.out / f"{stem}.md").write_text(table + "\n")
    (args.out / f"{stem}.json").write_text(json.dumps(summaries, indent=1))


if __name__ == "__main__":
    main()
