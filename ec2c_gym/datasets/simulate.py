"""The simulation side of recording: one env and operator per process, one episode per seed.

Needs only ec2c-gym itself (no LeRobot): :func:`simulate_episode` returns the frames and the
episode's metadata as plain numpy arrays and dicts, which :mod:`ec2c_gym.datasets.record`
writes through LeRobot's API. ``_Simulator`` runs it in worker processes, in seed order
(:mod:`ec2c_gym.datasets.record_ray` runs it on Ray).
"""

from __future__ import annotations

from collections import deque
from dataclasses import asdict
from typing import Any

import numpy as np

from ec2c_gym.episode import run_episode


def make_env_and_operator(
    env_id: str,
    *,
    cameras: tuple[str, ...] = (),
    image_size: tuple[int, int] = (96, 96),
    human_model: bool = True,
    human_config: Any = None,
    env_kwargs: dict[str, Any] | None = None,
) -> tuple[Any, Any]:
    """The env (EC, T_obs = 1) and operator a recording uses."""
    import gymnasium as gym

    import ec2c_gym  # noqa: F401  (registers the ids)
    from ec2c_gym.teleop import make_operator
    from ec2c_gym.teleop.human import HumanOperator

    env = gym.make(
        env_id,
        obs_mode="EC",
        obs_history=1,
        cameras=tuple(cameras),
        image_size=tuple(image_size),
        **(env_kwargs or {}),
    )
    operator = make_operator(env_id)
    if human_model:
        operator = HumanOperator(operator, human_config)
    return env, operator


def simulate_episode(env: Any, operator: Any, seed: int) -> dict[str, Any]:
    """Run one episode and return its frames (arrays, one row per frame) and metadata.

    Frame t holds the observation before step t and the command sent at step t (after the
    env's clipping); the observation after the last step has no command and is not kept.
    """
    u = env.unwrapped
    cams = tuple(u.obs_config.cameras)
    cols: dict[str, list[np.ndarray]] = {
        k: [] for k in ("execution", "command", "mismatch", "state", "environment_state", "action")
    }
    images: dict[str, list[np.ndarray]] = {c: [] for c in cams}

    def hook(obs: Any, info: Any, action: Any, next_obs: Any, next_info: Any) -> None:
        cols["execution"].append(info["execution"])
        cols["command"].append(info["command"])
        cols["mismatch"].append(info["mismatch"])
        cols["state"].append(obs["state"])
        cols["environment_state"].append(obs["task_state"])
        for c in cams:
            images[c].append(obs["images"][c])
        cols["action"].append(next_info["command"])  # as sent: after the workspace clip

    out = run_episode(env, operator, seed, on_step=hook)
    frames = {k: np.asarray(v, dtype=np.float64) for k, v in cols.items()}
    for c in cams:
        frames[f"images.{c}"] = np.asarray(images[c], dtype=np.uint8)
    meta = {
        "env_id": env.spec.id if env.spec is not None else None,
        "seed": int(seed),
        "success": out.success,
        "stages": out.stages,
        "steps": out.steps,
        "terminated": out.terminated,
        "truncated": out.truncated,
        "physics_unstable": out.unstable,
        "controller": asdict(u.episode_controller),
        "payload_mass": float(u.episode_controller.payload_mass),
        "object_masses": u.task.episode_params(u.record),
        "operator": type(getattr(operator, "inner", operator)).__name__,
        "operator_stats": operator.episode_stats(),
        "human_model": operator.episode_params() if hasattr(operator, "episode_params") else None,
    }
    return {"frames": frames, "meta": meta}


_WORKER: dict[str, Any] = {}


def _worker_init(spec: dict[str, Any]) -> None:
    from ec2c_gym.cluster import one_thread

    one_thread()
    _WORKER["env"], _WORKER["operator"] = make_env_and_operator(**spec)


def _worker_run(seed: int) -> dict[str, Any]:
    return simulate_episode(_WORKER["env"], _WORKER["operator"], seed)


class _Simulator:
    """Episodes of consecutive seeds, in seed order, from the main process or a worker pool."""

    def __init__(self, spec: dict[str, Any], workers: int, first_seed: int) -> None:
        self.next_seed = first_seed
        self.workers = workers
        self.pool = None
        if workers > 1:
            import multiprocessing as mp

            # spawn: the main process holds torch / LeRobot threads, which fork would copy.
            self.pool = mp.get_context("spawn").Pool(workers, _worker_init, (spec,))
            self.pending: deque[tuple[int, Any]] = deque()
        else:
            self.env, self.operator = make_env_and_operator(**spec)

    def __iter__(self):
        while True:
            if self.pool is None:
                seed = self.next_seed
                self.next_seed += 1
                yield seed, simulate_episode(self.env, self.operator, seed)
                continue
            while len(self.pending) < 2 * self.workers:
                self.pending.append(
                    (self.next_seed, self.pool.apply_async(_worker_run, (self.next_seed,)))
                )
                self.next_seed += 1
            seed, result = self.pending.popleft()
            yield seed, result.get()

    def close(self) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
            self.pool = None
        else:
            self.env.close()


# ---------------------------------------------------------------------- LeRobot side
