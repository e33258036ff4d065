"""Env steps per second beside raw ``mujoco.mj_step(model, data, nstep)`` on the same model.

For every registered id and obs_mode, one run times (a) ``env.unwrapped.step`` with
pre-generated actions (the scripted operator's commands, so the arm really moves and touches
things), (b) the same through ``gym.make``'s wrappers, and (c) raw ``mj_step`` with the same
substeps on a copy of the same model and state, and prints the ratios. Run it pinned to one
core for the README figures: ``taskset -c 0 python scripts/bench_step.py``.
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym
import mujoco

import ec2c_gym
from ec2c_gym.teleop import make_operator, rollout


def _time(fn, n: int) -> float:
    t0 = time.perf_counter()
    fn(n)
    return n / (time.perf_counter() - t0)


def bench(env_id: str, obs_mode: str, n: int, repeats: int) -> tuple[float, float, float]:
    env = gym.make(env_id, obs_mode=obs_mode)
    base = env.unwrapped
    # The operator's commands of one episode, replayed in a loop.
    actions = rollout(env, make_operator(env_id), seed=0).actions
    actions = [actions[i % len(actions)] for i in range(n)]

    def run_env(step, k: int) -> None:
        base.reset(seed=0)
        for i in range(k):
            _, _, term, trunc, _ = step(actions[i])
            if term or trunc:
                base.reset(seed=0)

    def run_raw(k: int) -> None:
        m, d = base.model, mujoco.MjData(base.model)
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        ctrl = d.ctrl.copy()
        for _ in range(k):
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d, base.n_substeps)

    def run_wrapped(k: int) -> None:
        env.reset(seed=0)
        for i in range(k):
            _, _, term, trunc, _ = env.step(actions[i])
            if term or trunc:
                env.reset(seed=0)

    best = [0.0, 0.0, 0.0]
    for _ in range(repeats):
        best[0] = max(best[0], _time(lambda k: run_env(base.step, k), n))
        best[1] = max(best[1], _time(run_wrapped, n))
        best[2] = max(best[2], _time(run_raw, n))
    env.close()
    return best[0], best[1], best[2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}"
    )
    print(
        f"mujoco {mujoco.__version__}, gymnasium {gym.__version__}, ec2c_gym {ec2c_gym.__version__}"
    )
    print(
        f"{'env id':22s} {'mode':4s} {'env/s':>8s} {'wrapped/s':>10s} {'raw/s':>8s} "
        f"{'env/raw':>8s} {'wrapped/raw':>12s}"
    )
    for env_id in ec2c_gym.ENV_SPECS:
        for mode in ("E", "C", "EC"):
            e, w, r = bench(env_id, mode, args.steps, args.repeats)
            print(
                f"{env_id:22s} {mode:4s} {e:8.0f} {w:10.0f} {r:8.0f} {e / r:8.2f} {w / r:12.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
