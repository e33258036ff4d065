"""A trained run's validation loss split by the phase of the episode each window starts in.

A policy's validation loss is one number over every window of its validation episodes; where in
the episode it is lost says whether the inputs hold what the chunk needs there. This reads the
run's own settings (``train_settings.json``) and split (``split.json``), rebuilds its training
view on ``--dataset`` (the recording it was trained on, or another of the same task and
cameras), and prints the loss of the run's best model (``pretrained_model``) in each phase,
the phases cut at ``--edges`` (frame indices within an episode, 60 a second):

    python tools/loss_by_phase.py RUN --dataset DATA --edges 130,210,330

Every window of a validation episode counts (the training's own validation draws a fixed
sample of them), with the training's fixed noise and prefixes.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import torch

from ec2c_gym.policies.checkpoint import load_checkpoint
from ec2c_gym.policies.prefix import MASK_KEY, PREFIX_KEY, training_prefix
from ec2c_gym.policies.train import spec_view


def phase_losses(run: Path, dataset: Path, edges: list[int]) -> list[tuple[str, int, float]]:
    """``(phase, windows, mean loss)`` for each phase of the run's validation episodes."""
    policy, pre, _, spec = load_checkpoint(run / "pretrained_model")
    settings = json.loads((run / "train_settings.json").read_text())
    view = spec_view(spec, dataset, settings)
    episodes = json.loads((run / "split.json").read_text())["validation_episodes"]
    episode = view.episode_of_item
    items = np.flatnonzero(np.isin(episode, episodes))
    first = {int(e): int(np.flatnonzero(episode == e)[0]) for e in episodes}
    frame = items - np.array([first[int(episode[i])] for i in items])
    cuts = [0, *edges, None]
    out = []
    with torch.random.fork_rng(), torch.no_grad():
        torch.manual_seed(12345)
        gen = torch.Generator().manual_seed(12345)
        for lo, hi in itertools.pairwise(cuts):
            chosen = items[(frame >= lo) & (frame < (hi if hi is not None else np.inf))]
            label = f"frames {lo}-{'end' if hi is None else hi}"
            if not len(chosen):
                out.append((label, 0, float("nan")))
                continue
            total = 0.0
            for chunk in np.array_split(chosen, max(1, len(chosen) // 256)):
                raw = view.batch(torch.from_numpy(chunk), previous_target=spec.inpaint_k_max > 0)
                if spec.inpaint_k_max > 0:
                    raw[PREFIX_KEY], raw[MASK_KEY] = training_prefix(
                        raw["action"], raw.pop("action_previous"), spec.inpaint_k_max, gen
                    )
                loss, _ = policy.forward(pre(raw))
                total += float(loss) * len(chunk)
            out.append((label, len(chosen), total / len(chosen)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", type=Path, help="a training run (ec2c-gym train)")
    parser.add_argument("--dataset", type=Path, required=True, help="the recording it read")
    parser.add_argument("--edges", default="130,210,330", help="comma-separated frame indices")
    args = parser.parse_args()
    try:
        edges = sorted(int(e) for e in args.edges.split(","))
    except ValueError:
        parser.error(f"--edges must be comma-separated integers, got {args.edges!r}")
    if not edges or edges[0] <= 0:
        parser.error(f"--edges must be positive frame indices, got {args.edges!r}")
    for name in ("train_settings.json", "split.json", "pretrained_model"):
        if not (args.run / name).exists():
            parser.error(f"{args.run} is not a training run: no {name}")
    torch.set_num_threads(1)
    for label, n, loss in phase_losses(args.run, args.dataset, edges):
        print(f"{label}: {n} windows, loss {loss:.4f}")


if __name__ == "__main__":
    main()
