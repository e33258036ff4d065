"""Digest of scripted-operator episodes, to check that a refactor leaves behaviour bit-identical.

Runs every registered id's operator for seeds 0-3, bare and with the human model, and prints
one SHA-256 per episode over every observation, reward, flag and info entry of every step
(bytes of the arrays, so equal digests mean equal bits). Run it on two commits and diff:

    python tools/trace_operators.py > after.txt
"""

from __future__ import annotations

import argparse
import hashlib
from typing import Any

import gymnasium as gym
import numpy as np

import ec2c_gym
from ec2c_gym.operators import make_operator
from ec2c_gym.operators.human import HumanOperator


def feed(h: Any, value: Any) -> None:
    """Hash ``value`` (nested dicts in key order, arrays by bytes, scalars by repr)."""
    if isinstance(value, dict):
        for key in sorted(value):
            h.update(str(key).encode())
            feed(h, value[key])
    elif isinstance(value, np.ndarray):
        h.update(str((value.dtype, value.shape)).encode())
        h.update(np.ascontiguousarray(value).tobytes())
    else:
        h.update(repr(value).encode())


def trace(env_id: str, seed: int, human: bool) -> tuple[str, int]:
    env = gym.make(env_id)
    operator = make_operator(env_id)
    if human:
        operator = HumanOperator(operator)
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    operator.reset(env, obs, info)
    feed(h, (obs, info))
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(operator(obs, info))
        steps += 1
        feed(h, obs)
        feed(h, info)
        feed(h, (reward, terminated, truncated))
        if terminated or truncated:
            break
    env.close()
    return h.hexdigest(), steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4)
    args = parser.parse_args()
    total = 0
    for env_id in ec2c_gym.REGISTRY:
        for human in (False, True):
            for seed in range(args.seeds):
                digest, steps = trace(env_id, seed, human)
                total += steps
                print(f"{env_id} seed={seed} human={human} steps={steps} {digest}", flush=True)
    print(f"total steps {total}")


if __name__ == "__main__":
    main()
