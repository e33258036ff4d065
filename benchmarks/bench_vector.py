"""Vector-env throughput beside single envs, Gymnasium's vector wrappers and raw batch stepping.

One run prints, for N = 1, 4, 16, 64 environments of one task (env steps per second, every
environment counted):

* ``vector``: :class:`ec2c_gym.EC2CVectorEnv` (``gym.make_vec(..., "vector_entry_point")``) on
  1 and 2 batch threads;
* ``loop``: N single envs stepped in a Python loop;
* ``sync``: Gymnasium's ``SyncVectorEnv``; ``async``: ``AsyncVectorEnv`` (one process per
  environment, so only for N <= 4 on this 2-core machine);
* ``raw``: ``mujoco.batch.Batch.step`` replaying the controls the vector env wrote, on the same
  thread count (the physics alone); vector and raw are timed in ``--repeats`` interleaved runs
  and the best of each is kept, as ``bench_step.py`` does (the VM's speed swings between runs);

and the two ratios (vector / loop, vector / raw). Then one single env with a
96 x 96 wrist camera rendered every tick (60 Hz) and every third tick (20 Hz): once in this
process (Mesa's llvmpipe with its default worker threads, so on both cores) and once in a
child process pinned to one core with ``LP_NUM_THREADS=0`` (the rasteriser on the env's own
thread, as :func:`ec2c_gym.cluster.one_thread` sets it in workers). The actions are the home
command plus small pre-generated noise, within one episode (no resets timed).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time

# MuJoCo picks its GL backend when it is imported: headless before the imports below.
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import mujoco
import numpy as np
from mujoco import batch as mjbatch

import ec2c_gym


def _actions(env_id: str, n: int, steps: int) -> np.ndarray:
    env = gym.make(env_id)
    _, info = env.reset(seed=0)
    rng = np.random.default_rng(0)
    home = np.asarray(info["command"])
    walk = np.cumsum(rng.normal(0.0, 0.0005, (steps, n, home.size)), axis=0)
    walk[..., 3:] = 0.0
    return home + walk


def bench_vector(
    env_id: str, actions: np.ndarray, nthread: int, repeats: int
) -> tuple[float, float]:
    """The vector env and raw batch stepping of the controls it wrote, best of ``repeats``
    interleaved runs each (the VM's speed swings between runs)."""
    steps, n, _ = actions.shape
    venv = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", nthread=nthread
    )
    u = venv.unwrapped
    venv.reset(seed=0)
    start = u.batch.state.copy()
    ctrls = np.empty((steps, *u.batch.bind("ctrl").shape))
    for t in range(steps):
        venv.step(actions[t])
        ctrls[t] = u.batch.bind("ctrl")
    raw = mjbatch.Batch(u.model, nsim=n, nthread=nthread)
    ctrl = raw.bind("ctrl")
    vec_s, raw_s = [], []
    for _ in range(repeats):
        venv.reset(seed=0)
        t0 = time.perf_counter()
        for t in range(steps):
            venv.step(actions[t])
        vec_s.append(time.perf_counter() - t0)
        # Raw: the same controls replayed from the same start on a batch of the same model.
        raw.state[:] = start
        t0 = time.perf_counter()
        for t in range(steps):
            ctrl[:] = ctrls[t]
            raw.step(nstep=u.scene.n_substeps)
        raw_s.append(time.perf_counter() - t0)
    venv.close()
    return n * steps / min(vec_s), n * steps / min(raw_s)


def bench_loop(env_id: str, actions: np.ndarray) -> float:
    steps, n, _ = actions.shape
    envs = [gym.make(env_id).unwrapped for _ in range(n)]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    t0 = time.perf_counter()
    for t in range(steps):
        for i, env in enumerate(envs):
            env.step(actions[t, i])
    return n * steps / (time.perf_counter() - t0)


def bench_gym_vector(env_id: str, actions: np.ndarray, mode: str) -> float:
    steps, n, _ = actions.shape
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode=mode)
    venv.reset(seed=0)
    t0 = time.perf_counter()
    for t in range(steps):
        venv.step(actions[t])
    rate = n * steps / (time.perf_counter() - t0)
    venv.close()
    return rate


def bench_camera(env_id: str, every: int, steps: int) -> float:
    env = gym.make(env_id, cameras=("wrist",), image_size=(96, 96), camera_every=every)
    actions = _actions(env_id, 1, steps)[:, 0]
    env.unwrapped.reset(seed=0)
    t0 = time.perf_counter()
    for t in range(steps):
        env.unwrapped.step(actions[t])
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def camera_line(env_id: str, steps: int) -> str:
    cam60 = bench_camera(env_id, 1, steps)
    cam20 = bench_camera(env_id, 3, steps)
    return f"60 Hz {cam60:.0f} steps/s, 20 Hz {cam20:.0f} steps/s"


def camera_one_core(env_id: str, steps: int) -> str:
    """The camera cells in a child process on one core, llvmpipe on the calling thread."""
    env = {**os.environ, "LP_NUM_THREADS": "0"}
    cmd = [sys.executable, __file__, "--camera-only", "--env", env_id, "--steps", str(steps)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--env", default="EC2C-PlugClear-v8", choices=sorted(ec2c_gym.REGISTRY))
    parser.add_argument("--steps", type=int, default=300, help="vector steps per measurement")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 4, 16, 64])
    parser.add_argument(
        "--repeats", type=int, default=3, help="interleaved vector / raw runs (best of each)"
    )
    parser.add_argument(
        "--camera-only", action="store_true", help="only the camera cells, pinned to one core"
    )
    args = parser.parse_args()
    if args.camera_only:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        print(camera_line(args.env, args.steps))
        return
    print(
        f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}"
    )
    print(f"mujoco {mujoco.__version__}, gymnasium {gym.__version__}, env {args.env}")
    print(
        f"{'N':>3s} {'loop/s':>8s} {'sync/s':>8s} {'async/s':>8s} {'vec1/s':>8s} {'raw1/s':>8s} "
        f"{'vec2/s':>8s} {'raw2/s':>8s} {'vec2/loop':>9s} {'vec1/raw1':>9s} {'vec2/raw2':>9s}"
    )
    for n in args.sizes:
        actions = _actions(args.env, n, args.steps)
        loop = bench_loop(args.env, actions)
        sync = bench_gym_vector(args.env, actions, "sync")
        asyn = bench_gym_vector(args.env, actions, "async") if n <= 4 else float("nan")
        v1, r1 = bench_vector(args.env, actions, 1, args.repeats)
        v2, r2 = bench_vector(args.env, actions, 2, args.repeats)
        print(
            f"{n:3d} {loop:8.0f} {sync:8.0f} {asyn:8.0f} {v1:8.0f} {r1:8.0f} {v2:8.0f} {r2:8.0f} "
            f"{v2 / loop:9.2f} {v1 / r1:9.2f} {v2 / r2:9.2f}",
            flush=True,
        )
    print(
        f"single env, one 96x96 wrist camera, llvmpipe threads: {camera_line(args.env, args.steps)}"
    )
    print(
        f"single env, one 96x96 wrist camera, one core (LP_NUM_THREADS=0): "
        f"{camera_one_core(args.env, args.steps)}"
    )


if __name__ == "__main__":
    main()
