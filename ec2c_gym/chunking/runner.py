"""Chunked policy execution with simulated inference latency.

:class:`ChunkRunner` runs episodes of an action-chunking policy on an EC2C env through the Rust
:class:`ec2c_gym._core.ChunkExecutor` in one of :data:`MODES` (their semantics, the
interpolation and the latency limits: there and ``rust/chunking.rs``), returning one
:class:`EpisodeReport` per episode. Latency is in seconds and becomes control ticks once per
inference, ``d = ceil(latency / control_dt)`` (:func:`ec2c_gym._core.latency_to_ticks`), drawn
from a seeded :class:`ec2c_gym._core.LatencyModel`; wall-clock time only with
``measure_latency=True``. A *chunk policy* is any callable ``policy(obs, prefix=None, mask=None)
-> chunk``, an array-like ``(horizon, action_dim)`` of absolute commands; ``"inpaint"`` calls it
with the committed prefix ``(horizon, action_dim)`` and mask ``(horizon,)``, the other modes as
``policy(obs)``. A ``reset`` method is called as ``policy.reset(env, obs, info)`` at every
episode start. LeRobot policies (with ``predict_action_chunk(batch)``) are wrapped in
:class:`LeRobotPolicyAdapter` (:func:`as_chunk_policy`). Modes and metrics: ``docs/chunking.md``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, Literal, cast, get_args

import gymnasium as gym
import numpy as np

from ec2c_gym import _core
from ec2c_gym.chunking.adapter import as_chunk_policy
from ec2c_gym.chunking.report import ChunkTrace, EpisodeReport, episode_report
from ec2c_gym.envs.episode import run_episode
from ec2c_gym.robot.checks import check_int

#: The executor modes as the type :class:`~ec2c_gym._core.ChunkExecutor` takes, in
#: documentation order.
_Mode = Literal["sync", "naive_async", "temporal_ensemble", "inpaint"]
#: The executor modes, in documentation order.
MODES: tuple[str, ...] = get_args(_Mode)


class ChunkRunner:
    """Runs episodes of a chunk policy with simulated inference latency.

    Per control tick: if the executor needs an inference, the observation of this tick is
    handed to the policy (conceptually it runs during the next ``d`` ticks), the chunk is
    delivered, and the executor's command for this tick is sent with ``env.step``. The first
    chunk starts from the command of ``env.reset`` (``info["command"]``), which the robot holds
    until a chunk takes effect.

    Args:
        env: a single EC2C env (e.g. ``gym.make("EC2C-PlugClear-v8")``; wrappers are fine).
            For a vector env, :class:`VectorChunkRunner` runs episodes in all its environments.
        policy: a chunk policy or a LeRobot policy (see the module docstring).
        mode: ``"sync"``, ``"naive_async"``, ``"temporal_ensemble"`` or ``"inpaint"``.
        horizon: model steps per chunk (the paper's 30).
        exec_horizon: model steps executed per chunk before the next inference; ``None``:
            15 (the paper's), or 1 for ``"temporal_ensemble"``, the only value it accepts.
        interp: control ticks per model step (3: 20 Hz policy at 60 Hz control).
        latency: seconds (a fixed latency) or a :class:`ec2c_gym._core.LatencyModel`. The
            runner uses a copy, reseeded at every episode from ``(seed, episode seed)``, so
            ``run_episode(s)`` replays exactly whatever ran before.
        ensemble_m: temporal-ensembling coefficient (ACT's 0.01).
        seed: seed of the latency draws.
        measure_latency: use the measured wall-clock time of each policy call instead of the
            latency model. The first call of the runner is a warm-up (compilation, caches): its
            time is never used, the latency model gives that inference's latency. In
            ``"inpaint"`` mode the prefix must be fixed before the call, so an inference uses
            the previous call's measured latency (the latency model's until one is measured),
            as a real deployment estimates it; in the other modes it uses its own call's time.
            Runs are then not reproducible.

    Raises:
        ValueError: invalid parameters (e.g. ``exec_horizon`` with temporal ensembling) or a
            latency above the mode's limit at some inference (``run_episode``).
        TypeError: a vector env, or a policy that is neither callable nor a LeRobot policy.
    """

    def __init__(
        self,
        env: gym.Env,
        policy: Any,
        mode: str = "inpaint",
        horizon: int = 30,
        exec_horizon: int | None = None,
        interp: int = 3,
        latency: float | _core.LatencyModel = 0.2,
        ensemble_m: float = 0.01,
        seed: int = 0,
        measure_latency: bool = False,
    ) -> None:
        if isinstance(env, gym.vector.VectorEnv):
            raise TypeError(
                "ChunkRunner drives a single env; VectorChunkRunner drives an EC2C vector env"
            )
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        # Checked here: the executor's Rust arguments would overflow on huge ints.
        check_int("horizon", horizon, 1, 10**6)
        check_int("interp", interp, 1, 10**6)
        if exec_horizon is not None:
            check_int("exec_horizon", exec_horizon, 1, 10**6)
        self.env = env
        self.policy = as_chunk_policy(policy)
        self.mode = mode
        self.control_dt = float(env.unwrapped.control_dt)  # type: ignore[attr-defined]
        action_dim = int(np.prod(env.action_space.shape))  # type: ignore[arg-type]
        self.executor = _core.ChunkExecutor(
            action_dim,
            horizon=horizon,
            exec_horizon=exec_horizon,
            interp=interp,
            mode=cast(_Mode, mode),  # one of MODES (checked above)
            ensemble_m=ensemble_m,
        )
        if isinstance(latency, _core.LatencyModel):
            self.latency_model = latency.copy()
        elif isinstance(latency, (int, float)) and not isinstance(latency, bool):
            self.latency_model = _core.LatencyModel.fixed(float(latency))
        else:
            raise TypeError(
                f"latency must be seconds or an ec2c_gym._core.LatencyModel, got "
                f"{type(latency).__name__}"
            )
        self.seed = check_int("seed", seed, 0, error=ValueError)
        self.measure_latency = bool(measure_latency)
        self._warmed_up = False
        self._estimate_ticks: int | None = None

    # ------------------------------------------------------------------ latency
    def _episode_seed(self, seed: int) -> int:
        ss = np.random.SeedSequence([self.seed, int(seed)])
        return int(ss.generate_state(1, dtype=np.uint64)[0])

    def start_episode(self, seed: int, env: Any, obs: Any, info: Any) -> ChunkTrace:
        """Prepare an episode from ``seed`` (its reset's ``obs`` and ``info``; ``env`` is
        handed to the policy's ``reset``): the latency draws reseeded from ``(seed, episode
        seed)``, the policy reset, the executor holding the reset's command. Returns the
        episode's trace, for :meth:`act`."""
        self.latency_model.reseed(self._episode_seed(seed))
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset(env, obs, info)
        self.executor.reset(info["command"])
        return ChunkTrace(info)

    def act(self, obs: Any, command: np.ndarray, trace: ChunkTrace) -> np.ndarray:
        """This tick's command: an inference first where the executor needs one (``obs`` may
        be a function returning the observation, called only then; ``command``: the last one
        sent)."""
        ex = self.executor
        if ex.needs_inference():
            trace.inference(self._infer(obs() if callable(obs) else obs, command))
        return ex.tick()

    def _checked(self, ticks: int, seconds: float | None = None) -> int:
        limit = self.executor.max_latency_ticks
        if limit is not None and ticks > limit:
            what = f"{ticks} ticks" if seconds is None else f"{seconds:.4f} s = {ticks} ticks"
            raise ValueError(
                f"inference latency {what} exceeds the {self.mode} limit of {limit} ticks "
                f"({limit * self.control_dt:.3f} s) for horizon {self.executor.horizon}, "
                f"exec_horizon {self.executor.exec_horizon}, interp {self.executor.interp}"
            )
        return ticks

    def _model_ticks(self) -> int:
        s = self.latency_model.sample()
        return self._checked(_core.latency_to_ticks(s, self.control_dt), s)

    def _timed_call(self, *args: Any, **kwargs: Any) -> tuple[Any, float | None]:
        """Calls the policy; returns its chunk and the measured seconds (None for warm-up)."""
        t = time.perf_counter()
        chunk = self.policy(*args, **kwargs)
        elapsed = time.perf_counter() - t
        if not self._warmed_up:
            self._warmed_up = True
            return chunk, None
        return chunk, elapsed

    def _uncommitted(self, command: np.ndarray) -> dict[str, np.ndarray]:
        """The prefix arguments of a prefix-trained policy outside ``"inpaint"`` mode: nothing
        committed (the current command repeated, mask 0), as it was trained for k = 0."""
        if not getattr(self.policy, "uses_prefix", False):
            return {}
        h = self.executor.horizon
        return {"prefix": np.tile(command, (h, 1)), "mask": np.zeros(h)}

    def begin_inference(self, command: np.ndarray) -> tuple[int, dict[str, np.ndarray]]:
        """An inference at this tick under the latency model (``command``: the last one sent):
        its latency in ticks and the policy's prefix arguments (the committed prefix in
        ``"inpaint"`` mode; nothing committed otherwise, for a prefix-trained policy). The
        chunk goes to :meth:`deliver`; the vector runner batches the calls in between."""
        d = self._model_ticks()
        committed = self.executor.begin_inference(d)
        if self.mode == "inpaint":
            return d, {"prefix": committed.prefix, "mask": committed.mask}
        return d, self._uncommitted(command)

    def deliver(self, chunk: Any) -> None:
        """The chunk of the inference :meth:`begin_inference` started."""
        self.executor.deliver_chunk(np.asarray(chunk, dtype=np.float64))

    def _infer(self, obs: dict[str, Any], command: np.ndarray) -> int:
        """Runs one inference at this tick (``command``: the last one sent); returns its
        latency in ticks."""
        ex = self.executor
        inpaint = self.mode == "inpaint"
        if not self.measure_latency:
            d, kwargs = self.begin_inference(command)
            self.deliver(self.policy(obs, **kwargs))
            return d
        if inpaint:
            d = self._estimate_ticks if self._estimate_ticks is not None else self._model_ticks()
            committed = ex.begin_inference(d)
            chunk, elapsed = self._timed_call(obs, prefix=committed.prefix, mask=committed.mask)
            if elapsed is not None:
                ticks = _core.latency_to_ticks(elapsed, self.control_dt)
                self._estimate_ticks = self._checked(ticks, elapsed)
        else:
            chunk, elapsed = self._timed_call(obs, **self._uncommitted(command))
            if elapsed is None:
                d = self._model_ticks()
            else:
                d = self._checked(_core.latency_to_ticks(elapsed, self.control_dt), elapsed)
            ex.begin_inference(d)
        ex.deliver_chunk(np.asarray(chunk, dtype=np.float64))
        return d

    # ------------------------------------------------------------------ episodes
    def run_episode(self, seed: int, on_step: Callable[..., None] | None = None) -> EpisodeReport:
        """Runs one episode from ``env.reset(seed=seed)`` until terminated or truncated;
        ``on_step(obs, info, action, next_obs, next_info)`` after every step (to watch it)."""
        traces: list[ChunkTrace] = []
        runner = self

        class _Ticks:
            """The episode loop's policy: the runner's command of each tick."""

            def reset(self, env: Any, obs: Any, info: Any) -> None:
                traces.append(runner.start_episode(seed, env, obs, info))

            def __call__(self, obs: Any, info: Any) -> np.ndarray:
                return runner.act(obs, info["command"], traces[-1])

        def hook(*step: Any) -> None:
            traces[-1].tick(step[-1])
            if on_step is not None:
                on_step(*step)

        out = run_episode(self.env, _Ticks(), seed, on_step=hook)
        return episode_report(out, self.mode, traces[-1], self.control_dt, self.executor.interp)

    def run(self, seeds: Any) -> list[EpisodeReport]:
        """:meth:`run_episode` for each seed, in order."""
        return [self.run_episode(int(s)) for s in seeds]
