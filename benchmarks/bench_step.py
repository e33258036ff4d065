"""Env steps per second beside raw ``mujoco.mj_step(model, data, nstep)`` on the same model.

For every registered id and obs_mode, one run times (a) ``env.unwrapped.step`` with
pre-generated actions (the scripted operator's commands, so the arm really moves, grasps and
inserts), (b) the same through ``gym.make``'s wrappers, and (c) raw ``mj_step`` with the same
substeps on the same model, replaying the actuator controls that (a) produced from the same
initial state, so that both do the same physics; it prints the ratios (best of the repeats,
interleaved). Run it pinned to one
core for the README figures: ``taskset -c 0 python benchmarks/bench_step.py``.
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym
import mujoco

import ec2c_gym
from ec2c_gym.operators import make_operator, rollout


def bench(env_id: str, obs_mode: str, n: int, repeats: int) -> tuple[float, ...]:
    env = gym.make(env_id, obs_mode=obs_mode)
    base = env.unwrapped
    # The operator's commands of one episode, replayed in a loop (reset when it ends).
    episode = rollout(env, make_operator(env_id), seed=0).actions
    actions = [episode[i % len(episode)] for i in range(n)]

    # The controls the env writes for those actions, and the states it resets to.
    ctrls, starts = [], []
    base.reset(seed=0)
    starts.append(mujoco.MjData(base.model))
    mujoco.mj_copyData(starts[-1], base.model, base.data)
    for i in range(n):
        _, _, term, trunc, _ = base.step(actions[i])
        ctrls.append(base.data.ctrl.copy())
        if i % len(episode) == len(episode) - 1 or term or trunc:
            base.reset(seed=0)
    n_substeps = base.n_substeps

    # Each runner returns the seconds spent in steps only; resets (timed separately by
    # ``reset_ms``) are excluded from both sides.
    def run_env(env_, k: int) -> float:
        env_.reset(seed=0)
        spent = 0.0
        for i in range(k):
            t0 = time.perf_counter()
            _, _, term, trunc, _ = env_.step(actions[i])
            spent += time.perf_counter() - t0
            if i % len(episode) == len(episode) - 1 or term or trunc:
                env_.reset(seed=0)
        return spent

    def run_raw(k: int) -> float:
        m = base.model
        d = mujoco.MjData(m)
        mujoco.mj_copyData(d, m, starts[0])
        spent = 0.0
        for i in range(k):
            t0 = time.perf_counter()
            d.ctrl[:] = ctrls[i]
            mujoco.mj_step(m, d, n_substeps)
            spent += time.perf_counter() - t0
            if i % len(episode) == len(episode) - 1:
                mujoco.mj_copyData(d, m, starts[0])
        return spent

    best = [0.0, 0.0, 0.0]
    for _ in range(repeats):
        best[0] = max(best[0], n / run_env(base, n))
        best[1] = max(best[1], n / run_env(env, n))
        best[2] = max(best[2], n / run_raw(n))
    t0 = time.perf_counter()
    for seed in range(50):
        base.reset(seed=seed)
    reset_ms = (time.perf_counter() - t0) / 50 * 1000
    env.close()
    return best[0], best[1], best[2], reset_ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}"
    )
    print(
        f"mujoco {mujoco.__version__}, gymnasium {gym.__version__}, ec2c_gym {ec2c_gym.__version__}"
    )
    print(
        f"{'env id':22s} {'mode':4s} {'env/s':>8s} {'wrapped/s':>10s} {'raw/s':>8s} "
        f"{'env/raw':>8s} {'wrapped/raw':>12s} {'reset ms':>9s}"
    )
    for env_id in ec2c_gym.REGISTRY:
        for mode in ("E", "C", "EC"):
            e, w, r, reset_ms = bench(env_id, mode, args.steps, args.repeats)
            print(
                f"{env_id:22s} {mode:4s} {e:8.0f} {w:10.0f} {r:8.0f} {e / r:8.2f} {w / r:12.2f}"
                f" {reset_ms:9.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
