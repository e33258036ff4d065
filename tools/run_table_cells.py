"""Some cells of a study's table, on the study's own cache keys, and their counts.

When a whole table does not fit the time at hand, this runs the cells of the chosen I/O rows
and tasks through the same cache ``ec2c-gym reproduce`` uses (``--out``), so that the full
table later reuses them, and prints each cell's count and stages.

    python tools/run_table_cells.py main_results --obs images --ios E2C,EC2C \\
        --tasks PlugClear,PlugBlind,Wipe --out reproduce_images [--seeds 0,1,2] [--ray]
        [--memory 8 --memory-stride 15]

``--seeds`` names the training seeds (``reproduce --seeds 3`` runs 0, 1 and 2), so that a
later seed's cells can run without the earlier ones; ``--columns`` keeps only the named
columns (``horizon_ablation --columns "T_obs = 9"``), all of them when left out.
"""

from __future__ import annotations

import argparse
import time

from ec2c_gym.datasets.training_view import OBS_INPUTS
from ec2c_gym.envs.memory import MEMORY_OF
from ec2c_gym.studies.cells import Cache, short_name
from ec2c_gym.studies.distributed import run_on_ray
from ec2c_gym.studies.reproduce import STUDIES
from ec2c_gym.studies.tables import Budget


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("table", choices=sorted(STUDIES))
    parser.add_argument("--out", required=True)
    parser.add_argument("--obs", default="state", choices=OBS_INPUTS)
    parser.add_argument("--policy", default="mlp")
    parser.add_argument("--ios", required=True, help="comma-separated row labels")
    parser.add_argument("--tasks", required=True, help="comma-separated task names")
    parser.add_argument("--columns", help="comma-separated column headers (default: all)")
    parser.add_argument("--ray", action="store_true", help="on a local Ray runtime")
    parser.add_argument("--quick", action="store_true", help="reproduce's tiny budget")
    parser.add_argument("--seeds", default="0", help="comma-separated training seeds")
    parser.add_argument("--memory", type=int, default=0, help="memory frames of every policy")
    parser.add_argument("--memory-stride", type=int, default=15, help="ticks between them")
    parser.add_argument("--memory-of", default="all", choices=MEMORY_OF, help="what they hold")
    args = parser.parse_args()
    ios, tasks = set(args.ios.split(",")), set(args.tasks.split(","))
    try:
        seeds = list(dict.fromkeys(int(s) for s in args.seeds.split(",")))
    except ValueError:
        parser.error(f"--seeds must be comma-separated integers, got {args.seeds!r}")
    if min(seeds) < 0:
        parser.error(f"--seeds must be non-negative, got {args.seeds!r}")
    budget = Budget(
        args.policy, args.quick, args.obs, args.memory, args.memory_stride, args.memory_of
    )
    table = STUDIES[args.table](budget)
    columns = set(args.columns.split(",")) if args.columns else set(table.columns)
    if unknown := columns - set(table.columns):
        parser.error(f"--columns: {args.table} has no column {sorted(unknown)[0]!r}")
    chosen = [
        (row.label, column, seed, cell)
        for seed in seeds
        for row in table.with_seed(seed).rows
        if row.label in ios
        for column, cell in zip(table.columns, row.cells, strict=True)
        if column in columns and short_name(cell.trial.policy.demos.env_id) in tasks
    ]
    cache = Cache(args.out)
    t = time.perf_counter()
    trials = list(dict.fromkeys(cell.trial for *_, cell in chosen))
    if args.ray:
        run_on_ray(cache, trials, "local")
    for label, column, seed, cell in chosen:
        summary = cache.trial(cell.trial)
        value = summary["success"] if cell.read == "success" else summary["stages"][cell.read]
        stages = {k: v["count"] for k, v in summary["stages"].items()}
        print(f"{label} | {column} | seed {seed} | {value['count']}/{value['n']} | {stages}")
    print(f"took {time.perf_counter() - t:.0f} s")


if __name__ == "__main__":
    main()
