"""Scripted-operator success on every id: the bare operator and the human model, 50 seeds each.

``python tools/operator_success.py [--episodes N]`` prints one line per id: successes of the
bare scripted operator and of :class:`ec2c_gym.operators.human.HumanOperator` over it, on seeds
0 .. N-1, with the default settings, the per-stage counts of the bare operator and the
operators' per-episode counts (``episode_stats``: retries, PlugBlind's corrections) summed over
the successful human-model episodes. ``--env ID`` (repeatable) limits it to those ids.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import ec2c_gym
from ec2c_gym.operators import make_operator, rollout
from ec2c_gym.operators.human import HumanOperator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--env", action="append", choices=sorted(ec2c_gym.REGISTRY))
    args = parser.parse_args()
    n = args.episodes
    for env_id in args.env or ec2c_gym.REGISTRY:
        env = gym.make(env_id)
        bare = [rollout(env, make_operator(env_id), s, record=False) for s in range(n)]
        human, counts = [], {}
        for s in range(n):
            operator = HumanOperator(make_operator(env_id))
            human.append(rollout(env, operator, s, record=False))
            if human[-1].success:
                for key, value in operator.episode_stats().items():
                    counts[key] = counts.get(key, 0) + value
        stages = {k: sum(ep.stages.get(k, False) for ep in bare) for k in bare[0].stages}
        print(
            f"{env_id:22s} bare {sum(ep.success for ep in bare):3d}/{n}  human model "
            f"{sum(ep.success for ep in human):3d}/{n}  stages (bare) {stages}  "
            f"counts (human, successful) {counts}",
            flush=True,
        )


if __name__ == "__main__":
    main()
