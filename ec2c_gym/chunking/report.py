"""An episode's report under chunked execution: the trace a runner keeps and what it measures."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ec2c_gym.envs.episode import EpisodeOutcome

#: The first held-out evaluation seed: every success rate the project reports (learned
#: policies, the ceilings) is measured on seeds from here, disjoint from every training and
#: recording seed (those count up from 0).
EVAL_SEED_START = 1_000_000
#: The two-sided 95 % normal quantile.
Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (``(nan, nan)`` for ``n = 0``)."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass
class EpisodeReport:
    """What one :meth:`ChunkRunner.run_episode` produced.

    Attributes:
        seed: the episode's seed (``env.reset(seed=seed)``).
        mode: the executor mode.
        success: ``info["is_success"]`` was true at some tick.
        stages: the task's stage flags, each true once reached during the episode.
        steps: env steps (control ticks) taken.
        jerk: mean jerk of the executed TCP trajectory (m/s^3), see :func:`motion_jerk`; from
            the true TCP position (``info["tcp_position"]``), not the encoders' noisy reading.
        jerk_max: the largest per-tick, per-arm jerk norm (m/s^3).
        n_inferences: policy calls (inferences begun).
        mean_latency_ticks: mean latency of those inferences in control ticks.
        latency_ticks: the latency of each inference in control ticks, in order.
        unstable: the episode was truncated because the physics became unstable.
        switch_jump_mm: mean over chunk switches (every inference but the first) of the
            largest per-tick change of the commanded TCP position (any arm) in the model step
            after the new chunk takes effect, in mm (see :func:`switch_jumps`).
        switch_jump_max_mm: the largest of them.
        first_switch_jump_mm: the jump at the first switch alone (the second inference): the
            switch from the chunk planned at rest, where a naive executor's jump was largest
            in the planner study.
    """

    seed: int
    mode: str
    success: bool
    stages: dict[str, bool]
    steps: int
    jerk: float
    jerk_max: float
    n_inferences: int
    mean_latency_ticks: float
    latency_ticks: list[int] = field(default_factory=list)
    unstable: bool = False
    switch_jump_mm: float = math.nan
    switch_jump_max_mm: float = math.nan
    first_switch_jump_mm: float = math.nan


def motion_jerk(positions: np.ndarray, dt: float) -> tuple[float, float]:
    """Mean and maximum jerk norm (m/s^3) of a sampled trajectory.

    ``positions`` is ``(T, n_arms, 3)`` (or ``(T, 3)``): the executed TCP position of each arm
    at every control tick, in metres. The jerk at tick ``t`` is the third forward difference
    ``(p[t+3] - 3 p[t+2] + 3 p[t+1] - p[t]) / dt**3``; its Euclidean norm is averaged over all
    ``T - 3`` ticks and all arms (mean) or maximised (max). Fewer than 4 samples give NaN.
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim == 2:
        p = p[:, None, :]
    if p.ndim != 3 or p.shape[-1] != 3:
        raise ValueError(f"positions must have shape (T, n_arms, 3) or (T, 3), got {p.shape}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt}")
    if p.shape[0] < 4:
        return math.nan, math.nan
    j = np.linalg.norm(np.diff(p, n=3, axis=0), axis=-1) / dt**3
    return float(j.mean()), float(j.max())


def switch_jumps(
    commands: np.ndarray, starts: list[int], latencies: list[int], interp: int
) -> tuple[float, float, float]:
    """Mean, maximum and first jump (mm) of the commanded TCP position at the chunk switches.

    ``commands`` is ``(T + 1, n_arms, 3)``: the commanded TCP position at reset and after each
    of ``T`` ticks. An inference begun at tick ``t0`` with latency ``d`` switches to its chunk
    at tick ``t0 + d``; its jump is the largest per-tick change ``|c[i] - c[i - 1]|`` over the
    ``interp`` ticks from there (a model step), which includes the motion itself (about the
    speed times the 16.7 ms tick). The first inference replaces the reset hold, not a chunk,
    and is left out; NaN (all three) without a switch.
    """
    c = np.asarray(commands, dtype=np.float64)
    step = np.linalg.norm(np.diff(c, axis=0), axis=-1).max(axis=-1)  # (T,): tick i -> i + 1
    jumps = []
    for t0, d in list(zip(starts, latencies, strict=True))[1:]:
        window = step[t0 + d : t0 + d + interp]
        if len(window):
            jumps.append(1000.0 * float(window.max()))
    if not jumps:
        return math.nan, math.nan, math.nan
    return float(np.mean(jumps)), float(np.max(jumps)), jumps[0]


class ChunkTrace:
    """What a chunked episode's report is computed from: the true executed and the commanded
    TCP positions (one ``(n_arms, 3)`` row per tick, reset included) and each inference's start
    tick and latency. Both runners keep one per episode."""

    def __init__(self, info: dict[str, Any]) -> None:
        self.executed: list[np.ndarray] = []
        self.commanded: list[np.ndarray] = []
        self.starts: list[int] = []
        self.latencies: list[int] = []
        self.tick(info)

    def tick(self, info: dict[str, Any]) -> None:
        """Records the positions of an info (the reset's, then one per step): the true TCP
        (``tcp_position``, not the encoders' noisy reading) and the command's."""
        self.executed.append(np.asarray(info["tcp_position"]).reshape(-1, 3))
        command = np.asarray(info["command"])
        self.commanded.append(command.reshape(len(command) // 7, 7)[:, :3])

    def inference(self, latency: int) -> None:
        """Records an inference begun at the current tick with ``latency`` ticks."""
        self.starts.append(len(self.executed) - 1)
        self.latencies.append(latency)


def episode_report(
    out: EpisodeOutcome, mode: str, trace: ChunkTrace, dt: float, interp: int
) -> EpisodeReport:
    """The report of a chunked episode from its outcome and its :class:`ChunkTrace`."""
    latencies = trace.latencies
    jerk, jerk_max = motion_jerk(np.stack(trace.executed), dt)
    commanded = np.stack(trace.commanded)
    jump, jump_max, jump_first = switch_jumps(commanded, trace.starts, latencies, interp)
    assert out.seed is not None, "a chunked episode always starts from a seed"
    return EpisodeReport(
        seed=int(out.seed),
        mode=mode,
        success=out.success,
        stages=out.stages,
        steps=out.steps,
        jerk=jerk,
        jerk_max=jerk_max,
        n_inferences=len(latencies),
        mean_latency_ticks=float(np.mean(latencies)) if latencies else math.nan,
        latency_ticks=latencies,
        unstable=out.unstable,
        switch_jump_mm=jump,
        switch_jump_max_mm=jump_max,
        first_switch_jump_mm=jump_first,
    )
