"""Chunked policy execution over an EC2C vector env: many episodes at once, as a loop runs them.

:class:`VectorChunkRunner` keeps one :class:`~ec2c_gym.chunking.ChunkRunner` per environment of
an :class:`ec2c_gym.envs.vector.EC2CVectorEnv` (its chunk executor and latency model, reseeded
per episode as the single runner reseeds its own), steps all environments together and hands
episodes to free environments in seed order: ``run(seeds)`` returns the reports
``ChunkRunner(gym.make(id), ...).run(seeds)`` returns, in seed order (tested). A policy with
``chunk_batch(observations, prefixes, masks, rows)`` and ``reset_row(row)``
(:class:`~ec2c_gym.policies.checkpoint.CheckpointPolicy`) is called once a tick for every row
that needs an inference, its sampling noise kept per row; any other policy once per such row,
and must keep no per-episode state. Policies that plan on a fork of a single env
(:class:`ec2c_gym.chunking.planner.OperatorChunkPolicy`) need :class:`ChunkRunner`. Measured
latency raises ``ValueError``, an ``OperatorChunkPolicy`` ``TypeError``.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np

from ec2c_gym.chunking.planner import OperatorChunkPolicy
from ec2c_gym.chunking.report import EpisodeReport, episode_report
from ec2c_gym.chunking.runner import ChunkRunner
from ec2c_gym.envs.episode import EpisodeOutcome, run_rows
from ec2c_gym.envs.vector import EC2CVectorEnv


class _Row:
    """One row's episode in progress: its runner, outcome and trace (a :class:`RowDriver`)."""

    def __init__(self, owner: VectorChunkRunner, row: int, seed: int, obs: Any, info: Any) -> None:
        self.owner, self.row = owner, row
        self.runner = owner.runners[row]
        venv = owner.envs
        row_info = venv.row_info(info, row)
        self.trace = self.runner.start_episode(seed, None, venv.row_obs(obs, row), row_info)
        self.outcome = EpisodeOutcome.start(seed, row_info)
        if owner.batched:
            # A batched policy (``chunk_batch``) keeps per-row state the runner's type omits.
            cast(Any, owner.runners[row].policy).reset_row(row)

    def act(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        row, venv = self.row, self.owner.envs
        return self.runner.act(lambda: venv.row_obs(obs, row), info["command"][row], self.trace)

    def step(self, obs: Any, info: Any, terminated: bool, truncated: bool) -> Any:
        row_info = self.owner.envs.row_info(info, self.row)
        self.outcome.tick(row_info)
        self.trace.tick(row_info)
        if not (terminated or truncated):
            return None
        self.outcome.unstable = bool(row_info["physics_unstable"])
        owner = self.owner
        interp = self.runner.executor.interp
        return episode_report(self.outcome, owner.mode, self.trace, owner.control_dt, interp)


class VectorChunkRunner:
    """Runs a chunk policy's episodes in every environment of an EC2C vector env.

    Args:
        envs: an :class:`ec2c_gym.envs.vector.EC2CVectorEnv` (``gym.make_vec(id, num_envs=N,
            vectorization_mode="vector_entry_point")``) in ``NEXT_STEP`` autoreset mode.
        policy: a chunk policy or a LeRobot policy (see the module docstring).
        **kwargs: :class:`ec2c_gym.chunking.runner.ChunkRunner`'s settings (mode, horizon,
            exec_horizon, interp, latency, ensemble_m, seed).

    Raises:
        TypeError: ``envs`` is not an EC2C vector env, or the policy plans on an env fork.
        ValueError: ``measure_latency``, or what :class:`ChunkRunner` rejects.
    """

    def __init__(self, envs: Any, policy: Any, **kwargs: Any) -> None:
        venv = getattr(envs, "unwrapped", envs)
        if not isinstance(venv, EC2CVectorEnv):
            raise TypeError(f"envs must be an EC2C vector env, got {type(envs).__name__}")
        if venv.metadata["autoreset_mode"].value != "NextStep":
            raise ValueError("VectorChunkRunner needs the vector env's NEXT_STEP autoreset mode")
        if kwargs.get("measure_latency"):
            raise ValueError("VectorChunkRunner does not measure latency; use a latency model")
        if isinstance(policy, OperatorChunkPolicy):
            raise TypeError("OperatorChunkPolicy plans on a fork of a single env: use ChunkRunner")
        self.envs = venv
        # One runner per environment: its executor and latency model; the vector env's single
        # env gives them the task's shapes and control period.
        self.runners = [
            ChunkRunner(venv.single_env, policy, **kwargs) for _ in range(venv.num_envs)
        ]
        self.mode = self.runners[0].mode
        self.control_dt = venv.control_dt
        self.batched = callable(getattr(self.runners[0].policy, "chunk_batch", None))

    def run(self, seeds: Any, on_done: Any = None) -> list[EpisodeReport]:
        """One episode per seed, spread over the environments; reports in seed order
        (``on_done()`` after each episode, as it ends)."""
        before = self._infer_rows if self.batched else None
        reports = {}
        for k, report in run_rows(self.envs, seeds, lambda *start: _Row(self, *start), before):
            reports[k] = report
            if on_done is not None:
                on_done()
        return [reports[k] for k in range(len(reports))]

    def _infer_rows(self, obs: Any, info: Any, drivers: dict[int, _Row]) -> None:
        """One batched policy call for the rows whose executor needs an inference this tick;
        each row's latency draw, prefix and trace as its own runner would make them."""
        need = [r for r, d in drivers.items() if d.runner.executor.needs_inference()]
        if not need:
            return
        started = [drivers[r].runner.begin_inference(info["command"][r]) for r in need]
        kwargs = [k for _, k in started]
        prefixes = np.stack([k["prefix"] for k in kwargs]) if "prefix" in kwargs[0] else None
        masks = np.stack([k["mask"] for k in kwargs]) if "mask" in kwargs[0] else None
        policy = cast(Any, self.runners[0].policy)  # batched: has chunk_batch (see __init__)
        views = [self.envs.row_obs(obs, r) for r in need]
        chunks = policy.chunk_batch(views, prefixes, masks, rows=need)
        for r, (d, _), chunk in zip(need, started, chunks, strict=True):
            drivers[r].runner.deliver(chunk)
            drivers[r].trace.inference(d)
