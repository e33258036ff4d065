"""How far outside its training data a checkpoint's inputs go in closed loop.

    python tools/input_range.py RUN [--episodes 5] [--mode sync] [--latency 0.1]
                                  [--env-kwargs '{"payload_mass": 0.5}']

Runs RUN's checkpoint (``<RUN>/pretrained_model``) on its task's held-out evaluation seeds in
the env setting ``--env-kwargs`` (a shift from training: a payload, a variation) and records
every input after the checkpoint's own normalisation: standard deviations of the training data
for the MLP, flow and ACT (mean-std; EC2C's E and C by their pooled statistics), the min-max
range mapped to [-1, 1] for diffusion. Prints, per input feature, the largest and the
99th-percentile magnitude over every inference, and the three entries that went farthest,
named from the recording (a flattened history's entries carry their frame, ``@-k``). Mean-std
inputs within about 3 are what the policy was trained on; tens are not (EC2C's Wipe policies
before the pooled statistics: their commanded tilt at 88-155). ``--json`` writes the numbers.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym.chunking.report import EVAL_SEED_START
from ec2c_gym.chunking.runner import MODES
from ec2c_gym.cluster import one_thread
from ec2c_gym.policies.checkpoint import CheckpointPolicy
from ec2c_gym.policies.evaluate import EvalError, checkpoint_runner
from ec2c_gym.policies.spec import run_spec

#: The normalised features inspected (the proprioception and the task state).
FEATURES = ("observation.state", "observation.environment_state")


def entry_names(spec: Any, feature: str, size: int) -> list[str]:
    """The names of ``feature``'s ``size`` entries, from the recording's ``meta/info.json``
    (indices where the recording is gone); a flattened history's frames are suffixed."""
    info = Path(spec.dataset) / "meta" / "info.json"
    names: list[str] = []
    if info.is_file():
        names = list(json.loads(info.read_text())["features"][feature].get("names") or [])
    if feature == "observation.state":  # the columns the I/O reads: E_..., C_... or both
        reads = spec.io.split("2")[0]
        names = [n for n in names if n.split("_")[0] in reads]
    if not names or size % len(names):
        return [f"{feature}[{i}]" for i in range(size)]
    frames = size // len(names)
    if frames == 1:
        return names
    return [f"{n}@-{frames - 1 - t}" for t in range(frames) for n in names]


def normalised_inputs(run: Path, env_kwargs: dict, episodes: int, mode: str, latency: float):
    """Every inference's normalised features (feature -> (inferences, entries)) and the spec."""
    policy = CheckpointPolicy(run / "pretrained_model")
    seen: dict[str, list[np.ndarray]] = {f: [] for f in FEATURES}
    pre = policy.pre

    def watched(batch: dict[str, Any]) -> dict[str, Any]:
        out = pre(batch)
        for feature in FEATURES:
            if feature in out:
                seen[feature].append(out[feature].detach().double().numpy().reshape(-1))
        return out

    policy.pre = watched
    env, runner = checkpoint_runner(policy, mode, latency, env_kwargs)
    runner.run(range(EVAL_SEED_START, EVAL_SEED_START + episodes))
    env.close()
    return {f: np.stack(v) for f, v in seen.items() if v}, policy.spec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--mode", default="sync")
    parser.add_argument("--latency", type=float, default=0.1)
    parser.add_argument("--env-kwargs", default="{}", help="JSON object of gym.make keywords")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    try:
        env_kwargs = json.loads(args.env_kwargs)
    except json.JSONDecodeError:
        parser.error(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    if not isinstance(env_kwargs, dict) or args.episodes < 1:
        parser.error("give --env-kwargs as a JSON object and --episodes >= 1")
    if args.mode not in MODES or not 0 <= args.latency < 1:
        parser.error(f"--mode must be one of {', '.join(MODES)} and --latency in [0, 1) s")
    try:
        run_spec(args.run)
    except ValueError as exc:
        parser.error(str(exc))
    one_thread()
    try:
        seen, spec = normalised_inputs(args.run, env_kwargs, args.episodes, args.mode, args.latency)
    except EvalError as exc:  # keywords that clash with the observation, or no such keyword
        parser.error(str(exc))
    report = {}
    for feature, z in seen.items():
        size = np.abs(z)
        peak = size.max(axis=0)
        names = entry_names(spec, feature, z.shape[1])
        top = [(names[i], float(peak[i])) for i in np.argsort(peak)[::-1][:3]]
        report[feature] = {"max": float(peak.max()), "p99": float(np.percentile(size, 99))}
        report[feature]["top"] = top
        tops = ", ".join(f"{n} {v:.1f}" for n, v in top)
        print(f"{feature}: max {peak.max():.1f}, p99 {report[feature]['p99']:.1f} sd ({tops})")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
