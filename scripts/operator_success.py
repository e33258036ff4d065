"""Scripted-operator success on every id: the bare operator and the human model, 50 seeds each.

``python scripts/operator_success.py [--episodes N]`` prints one line per id: successes of the
bare scripted operator and of :class:`ec2c_gym.teleop.human.HumanOperator` over it, on seeds
0 .. N-1, with the default settings, and the per-stage counts of the bare operator.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import ec2c_gym
from ec2c_gym.teleop import make_operator, rollout
from ec2c_gym.teleop.human import HumanOperator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=50)
    args = parser.parse_args()
    n = args.episodes
    for env_id in ec2c_gym.ENV_SPECS:
        env = gym.make(env_id)
        bare = [rollout(env, make_operator(env_id), s, record=False) for s in range(n)]
        human = [
            rollout(env, HumanOperator(make_operator(env_id)), s, record=False) for s in range(n)
        ]
        stages = {k: sum(ep.stages.get(k, False) for ep in bare) for k in bare[0].stages}
        print(
            f"{env_id:22s} bare {sum(ep.success for ep in bare):3d}/{n}  human model "
            f"{sum(ep.success for ep in human):3d}/{n}  stages (bare) {stages}",
            flush=True,
        )


if __name__ == "__main__":
    main()
