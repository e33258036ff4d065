"""Reliability soak: random actions on every id, counting what must never happen.

For each id, the action drivers run for ``--steps`` env steps each (and at least
``--episodes`` episodes): ``uniform`` (every command drawn uniformly from the workspace box,
orientations over +-pi), ``extreme`` (an adversary: every component at a random end of its
range, every tick) and ``smooth`` (a random walk of the command, 5 mm and 0.03 rad per tick at
most, toward random targets: a clumsy operator). The obs
mode cycles through E, C and EC by environment. Environments are stepped through the vector env
(bit-identical to single envs, tested), so a million steps per task fits in minutes.

Counted per id and driver: exceptions, non-finite observations or rewards, observations outside
the declared ``observation_space``, physics instabilities, objects flung faster than
``FLING_SPEED_M_S`` or further than ``FLING_DISTANCE_M`` from the base, successes under random
actions, the fastest arm joint and the finger slides' range, and the growth of the process's
resident memory. ``--contact-variation`` scales the hidden contact variation (default 1, the
envs' own). Prints one table. ``--seconds`` caps each cell's time (the CI runs a short
version through ``tests/test_soak.py``).
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from dataclasses import dataclass, field

import gymnasium as gym
import mujoco
import numpy as np
from tqdm import tqdm

import ec2c_gym
from ec2c_gym.robot.constants import WORKSPACE_HIGH, WORKSPACE_LOW

#: A loose object moving faster than this (m/s) counts as flung: the documented bound (the
#: fastest measured under 10^6 adversarial steps per task is 7.85 m/s, a plug struck by the
#: hand; before the joint velocity limits, 16 m/s). One further than FLING_DISTANCE_M from the
#: base (m) is counted apart: a struck object can roll off the table.
FLING_SPEED_M_S = 8.0
FLING_DISTANCE_M = 2.0
#: The smooth driver's largest command change per tick: position (m) and angle (rad).
SMOOTH_STEP = (0.005, 0.03)


@dataclass
class Cell:
    env_id: str
    driver: str
    steps: int = 0
    episodes: int = 0
    exceptions: int = 0
    first_exception: str = ""
    non_finite: int = 0
    out_of_space: int = 0
    out_of_space_keys: set[str] = field(default_factory=set)
    unstable: int = 0
    flung: int = 0
    far: int = 0
    successes: int = 0
    max_joint_speed: float = 0.0
    max_object_speed: float = 0.0
    max_object_distance: float = 0.0
    finger_range: tuple[float, float] = (np.inf, -np.inf)
    seconds: float = 0.0
    rss_growth_mb: float = 0.0


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def _free_joints(model: mujoco.MjModel) -> tuple[list[int], list[int]]:
    """qpos and qvel addresses of the loose objects: free joints whose body no weld holds (Wipe's
    wiper is welded to the hand, so it moves as the tool does)."""
    welded = set()
    for e in range(model.neq):
        if model.eq_type[e] != mujoco.mjtEq.mjEQ_WELD:
            continue
        for obj in (model.eq_obj1id[e], model.eq_obj2id[e]):
            site = model.eq_objtype[e] == mujoco.mjtObj.mjOBJ_SITE
            welded.add(int(model.site_bodyid[obj]) if site else int(obj))
    free = [
        j
        for j in range(model.njnt)
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE and model.jnt_bodyid[j] not in welded
    ]
    return [int(model.jnt_qposadr[j]) for j in free], [int(model.jnt_dofadr[j]) for j in free]


class _Smooth:
    def __init__(self, rng: np.random.Generator, start: np.ndarray) -> None:
        arms = start.shape[1] // 7
        self.rng, self.cmd = rng, start.copy()
        self.low, self.high = np.tile(WORKSPACE_LOW, arms), np.tile(WORKSPACE_HIGH, arms)
        self.step = np.tile([*(SMOOTH_STEP[0],) * 3, *(SMOOTH_STEP[1],) * 3, 0.002], arms)
        self.target = self._draw(len(start))

    def _draw(self, n: int) -> np.ndarray:
        # Targets in the inner half of the box and within +-1 rad: reachable, mostly.
        mid, half = (self.low + self.high) / 2, (self.high - self.low) / 4
        half = np.minimum(half, 1.0)
        return mid + self.rng.uniform(-1, 1, (n, len(mid))) * half

    def __call__(self) -> np.ndarray:
        delta = np.clip(self.target - self.cmd, -self.step, self.step)
        self.cmd = self.cmd + delta
        done = np.all(np.abs(self.target - self.cmd) < 1e-9, axis=1)
        if done.any():
            self.target[done] = self._draw(int(done.sum()))
        return self.cmd.copy()


def _check_obs(cell: Cell, space: gym.spaces.Dict, obs: dict, n: int) -> None:
    for key, sub in space.spaces.items():
        if key == "images":
            continue
        x = obs[key].reshape(n, -1)
        low, high = sub.low.reshape(-1), sub.high.reshape(-1)
        if not np.isfinite(x).all():
            cell.non_finite += int((~np.isfinite(x)).any(axis=1).sum())
        bad = ((x < low) | (x > high)).any(axis=1)
        if bad.any():
            cell.out_of_space += int(bad.sum())
            cell.out_of_space_keys.add(key)


def run_cell(env_id: str, driver: str, args: argparse.Namespace, seed: int) -> Cell:
    cell = Cell(env_id, driver)
    n = args.num_envs
    modes = ("E", "C", "EC")
    envs = [
        gym.make_vec(
            env_id,
            num_envs=n,
            vectorization_mode="vector_entry_point",
            nthread=args.threads,
            obs_mode=mode,
            contact_variation=args.contact_variation,
        )
        for mode in modes
    ]
    rng = np.random.default_rng(seed)
    rss0, t0 = _rss_mb(), time.perf_counter()
    qadr, vadr = _free_joints(envs[0].unwrapped.model)
    per_mode = max(1, args.steps // len(modes))
    bar = tqdm(
        total=args.steps,
        unit="step",
        desc=f"{env_id} {driver}",
        leave=False,
        file=sys.stderr,
        disable=args.quiet,
    )
    for k, venv in enumerate(envs):
        u = venv.unwrapped
        arm_dofs = np.concatenate([a.qpos_adr for a in u.scene.arms])  # hinge: qpos = dof
        fingers = np.concatenate([a.finger_qpos_adr for a in u.scene.arms])
        qpos, qvel = u.batch.bind("qpos"), u.batch.bind("qvel")
        try:
            obs, info = venv.reset(seed=seed * 1000 + k)
        except Exception as exc:
            cell.exceptions += 1
            cell.first_exception = cell.first_exception or repr(exc)
            continue
        smooth = _Smooth(rng, info["command"])
        steps = 0
        while steps < per_mode or cell.episodes < args.episodes * (k + 1) / len(modes):
            if time.perf_counter() - t0 > args.seconds:
                break
            if driver == "uniform":
                actions = rng.uniform(venv.action_space.low, venv.action_space.high)
            elif driver == "extreme":
                corner = rng.integers(0, 2, venv.action_space.shape).astype(bool)
                actions = np.where(corner, venv.action_space.high, venv.action_space.low)
            else:
                actions = smooth()
            try:
                obs, reward, term, trunc, info = venv.step(actions)
            except Exception as exc:
                cell.exceptions += 1
                cell.first_exception = cell.first_exception or repr(exc)
                obs, info = venv.reset()
                smooth = _Smooth(rng, info["command"])
                continue
            steps += n
            bar.update(n)
            _check_obs(cell, venv.single_observation_space, obs, n)
            if not np.isfinite(reward).all():
                cell.non_finite += int((~np.isfinite(reward)).sum())
            cell.unstable += int(info["physics_unstable"].sum())
            ended = term | trunc
            cell.episodes += int(ended.sum())
            cell.successes += int((info["is_success"] & ended).sum())
            cell.max_joint_speed = max(cell.max_joint_speed, float(np.abs(qvel[:, arm_dofs]).max()))
            f = qpos[:, fingers]
            cell.finger_range = (
                min(cell.finger_range[0], float(f.min())),
                max(cell.finger_range[1], float(f.max())),
            )
            for qa, va in zip(qadr, vadr, strict=True):
                speed = np.linalg.norm(qvel[:, va : va + 3], axis=1)
                dist = np.linalg.norm(qpos[:, qa : qa + 2], axis=1)
                cell.max_object_speed = max(cell.max_object_speed, float(speed.max()))
                cell.max_object_distance = max(cell.max_object_distance, float(dist.max()))
                cell.flung += int((speed > FLING_SPEED_M_S).sum())
                cell.far += int((dist > FLING_DISTANCE_M).sum())
        cell.steps += steps
        venv.close()
    bar.close()
    cell.seconds = time.perf_counter() - t0
    cell.rss_growth_mb = _rss_mb() - rss0
    return cell


HEADER = (
    f"{'env id':22s} {'driver':7s} {'steps':>9s} {'episodes':>8s} {'exc':>4s} {'nonfin':>6s} "
    f"{'outspace':>8s} {'unstable':>8s} {'flung':>6s} {'far':>6s} {'success':>7s} {'max qd':>7s} "
    f"{'obj m/s':>7s} {'obj m':>6s} {'finger m':>15s} {'rss MB':>7s} {'s':>6s}"
)


def row(c: Cell) -> str:
    keys = f" ({','.join(sorted(c.out_of_space_keys))})" if c.out_of_space_keys else ""
    return (
        f"{c.env_id:22s} {c.driver:7s} {c.steps:9d} {c.episodes:8d} {c.exceptions:4d} "
        f"{c.non_finite:6d} {c.out_of_space:8d} {c.unstable:8d} {c.flung:6d} {c.far:6d} "
        f"{c.successes:7d} "
        f"{c.max_joint_speed:7.2f} {c.max_object_speed:7.2f} {c.max_object_distance:6.2f} "
        f"{c.finger_range[0]:7.4f}..{c.finger_range[1]:6.4f} {c.rss_growth_mb:7.1f} "
        f"{c.seconds:6.0f}{keys}"
    )


def main(argv: list[str] | None = None) -> list[Cell]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ids", nargs="+", default=sorted(ec2c_gym.REGISTRY))
    parser.add_argument(
        "--drivers",
        nargs="+",
        default=["uniform", "extreme", "smooth"],
        choices=["uniform", "extreme", "smooth"],
    )
    parser.add_argument("--steps", type=int, default=1_000_000, help="env steps per cell")
    parser.add_argument("--episodes", type=int, default=0, help="at least this many per cell")
    parser.add_argument("--seconds", type=float, default=float("inf"), help="time cap per cell")
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--contact-variation",
        type=float,
        default=1.0,
        help="the hidden contact variation's scale (the envs' default 1; 2: its widest)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    print(HEADER, flush=True)
    cells = []
    for env_id in args.ids:
        for driver in args.drivers:
            cells.append(run_cell(env_id, driver, args, args.seed))
            print(row(cells[-1]), flush=True)
    return cells


if __name__ == "__main__":
    main(sys.argv[1:])
