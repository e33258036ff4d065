"""The vector env: N simulations of one task on ``mujoco.batch.Batch`` and the batched Rust core.

``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` builds an
:class:`EC2CVectorEnv` for every registered id. Environment ``i`` is bit-identical to a single
env made with ``gym.make(id, ...)``, reset with seed ``seed + i`` and given row ``i`` of every
action (tested for every id).

Per step there is no Python loop over environments in the physics and robot-stack path: one
``ArmStackBatch.command`` call (IK of all N commands), one ``Batch.step`` (all N simulations on
the batch's thread pool, the GIL released), one ``ArmStackBatch.observe_qpos`` call (FK,
mismatch and history of all N arms). The task hooks (mechanisms, evaluation, task state) run
per environment on row views of the batch's arrays, as the single env runs them on its
``MjData``.

Resets run the single env's own reset on a private scratch env (same task and settings), so
every episode is drawn exactly as a single env draws it; the scratch's integration state, task
record, noise, stack and episode model fields (masses, controller settings) are then copied
into the environment's row (``Batch.expand`` for per-simulation model fields, ``set_const`` for
the constants they derive).

Autoreset follows Gymnasium: ``NEXT_STEP`` (the default: the step after an episode ends resets
that environment and returns its first observation with reward 0) or ``SAME_STEP`` (the final
observation and info go to ``info["final_obs"]`` / ``info["final_info"]``).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from mujoco import batch as mjbatch

from ec2c_gym import _core
from ec2c_gym.config import check_int
from ec2c_gym.constants import WRENCH_DIM
from ec2c_gym.envs.base import EC2CEnv

#: MjData fields the task hooks and the TCP wrench read (row views of the batch's arrays).
_ROW_FIELDS = (
    "qpos",
    "qvel",
    "ctrl",
    "mocap_pos",
    "mocap_quat",
    "eq_active",
    "xpos",
    "xmat",
    "site_xpos",
    "site_xmat",
    "geom_xpos",
    "geom_xmat",
    "sensordata",
)
#: Model fields an episode may change (masses, controller settings): per simulation.
_EPISODE_MODEL_FIELDS = (
    "body_mass",
    "body_inertia",
    "body_gravcomp",
    "actuator_gainprm",
    "actuator_biasprm",
    "actuator_delay",
)


class _Row:
    """One simulation of the batch seen as an ``MjData``: the fields the hooks use."""

    __slots__ = _ROW_FIELDS

    def __init__(self, arrays: dict[str, np.ndarray], i: int) -> None:
        for name in _ROW_FIELDS:
            setattr(self, name, arrays[name][i])


class EC2CVectorEnv(VectorEnv):
    """``num_envs`` copies of one EC2C env, stepped together; see the module docstring.

    Args:
        env_class: the single env's class (e.g. :class:`ec2c_gym.envs.PlugClearEnv`).
        num_envs: N, at least 1.
        nthread: threads of the batch's pool (default: ``min(N, os.cpu_count())``).
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP``.
        max_episode_steps: truncate each episode after this many steps (``make_vec`` passes
            the registered limit); None: the task's nominal length.
        **env_kwargs: the single env's keyword arguments (the same for every environment;
            per-environment settings go through ``reset(options=...)``). Cameras and
            rendering are not supported here.
    """

    def __init__(
        self,
        env_class: type[EC2CEnv],
        num_envs: int,
        *,
        nthread: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        max_episode_steps: int | None = None,
        **env_kwargs: Any,
    ) -> None:
        n = check_int("num_envs", num_envs, 1, 100_000)
        threads = min(n, os.cpu_count() or 1) if nthread is None else nthread
        threads = check_int("nthread", threads, 1, 1024)
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {mode}")
        if env_kwargs.get("cameras") or env_kwargs.get("render_mode"):
            raise ValueError("the vector env renders nothing: use cameras=() and no render_mode")
        scratch = env_class(**env_kwargs)
        self._limit = (
            check_int("max_episode_steps", max_episode_steps, 1, 10**9)
            if max_episode_steps is not None
            else scratch.episode_steps
        )
        self._scratch = scratch
        self.num_envs = n
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        self.single_action_space = scratch.action_space
        self.single_observation_space = scratch.observation_space
        self.action_space = batch_space(scratch.action_space, n)
        self.observation_space = batch_space(scratch.observation_space, n)
        self.task, self.scene = scratch.task, scratch.scene
        self.n_arms = scratch.n_arms
        self.control_dt = scratch.control_dt

        model = scratch.model
        self.model = model
        self.batch = mjbatch.Batch(model, nsim=n, nthread=threads)
        self._arrays = {name: self.batch.bind(name) for name in _ROW_FIELDS}
        self._qpos = self._arrays["qpos"]
        self._ctrl = self._arrays["ctrl"]
        self._rows = [_Row(self._arrays, i) for i in range(n)]
        self._template = {name: getattr(model, name).copy() for name in _EPISODE_MODEL_FIELDS}
        self._expanded: dict[str, np.ndarray] = {}
        self._episode_sig: list[Any] = [None] * n
        self._stacks = _core.ArmStackBatch(scratch._stack, n)
        self._ctrl_idx = self.scene.ctrl_idx
        self._records: list[Any] = [None] * n
        self._noise: list[np.ndarray] = [np.zeros((1, self.task.task_state_dim))] * n
        self._ticks = np.zeros(n, dtype=np.int64)
        self._steps = np.zeros(n, dtype=np.int64)
        self._fresh_stacks: dict[int, Any] = {}
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._warnings_seen = np.zeros(n, dtype=np.int64)
        self._done = np.zeros(n, dtype=bool)
        self._last_obs: dict[str, np.ndarray] | None = None
        self._last_info: list[dict[str, Any]] = [{} for _ in range(n)]
        self._obs_keys = list(scratch.observation_space.spaces)
        self._has_task_state = scratch.obs_config.task_state

    # ------------------------------------------------------------------ resets
    def _reset_one(
        self, i: int, seed: int | None, options: dict[str, Any] | None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Environment ``i``'s reset, run by the scratch env and copied into row ``i``."""
        s = self._scratch
        if seed is not None or self._rngs[i] is None:
            obs, info = s.reset(seed=seed, options=options)
        else:
            s._np_random = self._rngs[i]
            obs, info = s.reset(options=options)
        self._rngs[i] = s.np_random
        st = s.get_state()
        self._load_episode_model(i, (st.controller, tuple(sorted(s._masses.items()))))
        self.batch.state[i] = st.physics
        self.batch.warning[i, :, 0] = s.data.warning.lastinfo
        self.batch.warning[i, :, 1] = s.data.warning.number
        self._warnings_seen[i] = int(s.data.warning.number.sum())
        self._stacks.set(i, st.stack)
        self._fresh_stacks[i] = st.stack
        self._records[i], self._noise[i], self._ticks[i] = st.record, st.noise, 0
        self._steps[i] = 0
        self._last_info[i] = info
        return obs, info

    def _load_episode_model(self, i: int, signature: Any) -> None:
        """Copy the scratch model's episode fields into simulation ``i`` where they differ."""
        if signature == self._episode_sig[i]:
            return
        self._episode_sig[i] = signature
        b, model = self.batch, self._scratch.model
        for name in _EPISODE_MODEL_FIELDS:
            value = getattr(model, name)
            field = self._expanded.get(name)
            if field is None:
                if np.array_equal(value, self._template[name]):
                    continue
                field = self._expanded[name] = b.expand(name)
            field[i] = value
        b.set_const([i])

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Reset every environment: ``seed`` an int (environment i gets seed + i) or a list.

        ``options`` as the single env's, applied to every environment; ``options["reset_mask"]``
        (bool, N) resets only those.
        """
        n = self.num_envs
        opts = dict(options or {})
        mask = np.asarray(opts.pop("reset_mask", np.ones(n, dtype=bool)), dtype=bool)
        if mask.shape != (n,):
            raise ValueError(f"options['reset_mask'] must have shape ({n},), got {mask.shape}")
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, (list, tuple)) and len(seed) == n:
            seeds = list(seed)
        else:
            raise ValueError(f"seed must be None, an int or a list of {n} seeds, got {seed!r}")
        results = {i: self._reset_one(i, seeds[i], opts) for i in np.flatnonzero(mask)}
        self._done[mask] = False
        obs = self._gather_obs(results, previous=self._last_obs)
        self._last_obs = obs
        return obs, self._batch_infos([self._last_info[i] for i in range(n)])

    # ------------------------------------------------------------------ step
    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, Any], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._last_obs is None:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != self.action_space.shape:
            raise ValueError(
                f"actions must have shape {self.action_space.shape} (7 per arm per env), "
                f"got {actions.shape}"
            )
        next_step = self.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        resetting = self._done.copy() if next_step else np.zeros(n, dtype=bool)
        live = ~resetting
        self._fresh_stacks.clear()
        reset_results = {i: self._reset_one(i, None, None) for i in np.flatnonzero(resetting)}
        if resetting.any():
            # A resetting environment neither takes a command nor steps: it keeps its reset
            # state, and its stack is put back after the batched calls below.
            actions = np.where(resetting[:, None], self._stacks.current()["command_now"], actions)
        targets, widths, clipped, ik_ok = self._stacks.command(actions)
        ctrl = self.scene.ctrl_values(targets, widths)
        if resetting.any():
            ctrl[resetting] = self._ctrl[resetting][:, self._ctrl_idx]
        self._ctrl[:, self._ctrl_idx] = ctrl
        live_ids = np.flatnonzero(live)
        if len(live_ids) == n:
            self.batch.step(nstep=self.scene.n_substeps)
        elif len(live_ids):
            self.batch.step(live_ids, nstep=self.scene.n_substeps)
        self._ticks[live] += 1
        self._steps[live] += 1
        seen = self.batch.warning[:, :, 1].sum(axis=1)
        unstable = live & (seen != self._warnings_seen)
        self._warnings_seen[:] = seen
        qpos = self._qpos
        if unstable.any() or resetting.any():
            # MuJoCo resets an unstable simulation itself; a finite stand-in keeps the
            # batched call valid, and those rows repeat their last observation below.
            qpos = qpos.copy()
            qpos[unstable | resetting] = self.model.qpos0
        out = self._stacks.observe_qpos(qpos)
        for i, stack in self._fresh_stacks.items():
            self._stacks.set(i, stack)
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos: list[dict[str, Any]] = [None] * n  # type: ignore[list-item]
        task_states = np.zeros((n, self.task.task_state_dim))
        task = self.task
        for i in live_ids:
            if unstable[i]:
                infos[i] = {
                    **self._last_info[i],
                    "stages": {},
                    "is_success": False,
                    "tcp_wrench": np.zeros(WRENCH_DIM * self.n_arms),
                    "command_clipped": bool(clipped[i]),
                    "ik_converged": bool(ik_ok[i]),
                    "physics_unstable": True,
                }
                truncated[i] = True
                task_states[i] = self._last_obs["task_state"][i] if self._has_task_state else 0
                continue
            row, record = self._rows[i], self._records[i]
            task.update(row, record)
            ev = task.evaluate(row, record)
            rewards[i] = ev.reward
            terminated[i] = bool(ev.success and task.terminate_on_success) or ev.failed
            truncated[i] = not terminated[i] and self._steps[i] >= self._limit
            if self._has_task_state:
                noise = self._noise[i]
                task_states[i] = task.task_state(row, record) + noise[self._ticks[i] % len(noise)]
            infos[i] = self._info(i, out, ev, bool(clipped[i]), bool(ik_ok[i]))
        obs = self._batched_obs(out, task_states)
        for i in np.flatnonzero(unstable):
            for key in obs:
                obs[key][i] = self._last_obs[key][i]
        for i, (r_obs, r_info) in reset_results.items():
            for key in obs:
                obs[key][i] = r_obs[key]
            infos[i] = r_info
        ended = terminated | truncated
        final = None
        if self.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP and ended.any():
            final = ({k: v.copy() for k, v in obs.items()}, [infos[i] for i in range(n)])
            for i in np.flatnonzero(ended):
                r_obs, r_info = self._reset_one(i, None, None)
                for key in obs:
                    obs[key][i] = r_obs[key]
                infos[i] = r_info
        for i in live_ids:
            self._last_info[i] = infos[i]
        self._done = ended if final is None else np.zeros(n, dtype=bool)
        self._last_obs = obs
        info = self._batch_infos(infos)
        if final is not None:
            info["final_obs"] = final[0]
            info["final_info"] = self._batch_infos(final[1])
            info["_final_obs"] = info["_final_info"] = ended
        return obs, rewards, terminated, truncated, info

    # ------------------------------------------------------------------ assembly
    def _batched_obs(self, out: dict[str, np.ndarray], task_states: np.ndarray) -> dict[str, Any]:
        obs: dict[str, Any] = {}
        for key in self._obs_keys:
            obs[key] = task_states if key == "task_state" else out[key]
        return obs

    def _gather_obs(
        self, results: dict[int, tuple[dict[str, Any], dict[str, Any]]], previous: Any
    ) -> dict[str, Any]:
        obs = {}
        for key in self._obs_keys:
            space = self.observation_space[key]
            arr = (
                np.zeros(space.shape, dtype=space.dtype)
                if previous is None
                else previous[key].copy()
            )
            for i, (o, _) in results.items():
                arr[i] = o[key]
            obs[key] = arr
        return obs

    def _info(self, i: int, out: dict[str, np.ndarray], ev: Any, clipped: bool, ik_ok: bool):
        row = self._rows[i]
        arms = self.scene.arms
        wrench = (
            arms[0].tcp_wrench(row)
            if len(arms) == 1
            else np.concatenate([a.tcp_wrench(row) for a in arms])
        )
        return {
            "command": out["command_now"][i],
            "execution": out["execution_now"][i],
            "mismatch": out["mismatch"][i],
            "tcp_wrench": wrench,
            "stages": ev.stages,
            "is_success": bool(ev.success),
            "command_clipped": clipped,
            "ik_converged": ik_ok,
            "physics_unstable": False,
        }

    def _batch_infos(self, infos: list[dict[str, Any]]) -> dict[str, Any]:
        """Per-environment infos batched the Gymnasium way (arrays plus ``_key`` masks)."""
        n = self.num_envs
        every = np.ones(n, dtype=bool)
        out: dict[str, Any] = {}
        for key in ("command", "execution", "mismatch", "tcp_wrench"):
            out[key] = np.stack([info[key] for info in infos])
            out["_" + key] = every
        for key in ("is_success", "command_clipped", "ik_converged", "physics_unstable"):
            out[key] = np.array([info[key] for info in infos], dtype=bool)
            out["_" + key] = every
        names = sorted({k for info in infos for k in info["stages"]})
        stages = {}
        for k in names:
            stages[k] = np.array([info["stages"].get(k, False) for info in infos], dtype=bool)
            stages["_" + k] = np.array([k in info["stages"] for info in infos], dtype=bool)
        out["stages"], out["_stages"] = stages, every
        return out

    def close_extras(self, **kwargs: Any) -> None:
        self._scratch.close()


def vector_entry_point(env_class: type[EC2CEnv]):
    """The ``vector_entry_point`` of one registered id (for ``gym.make_vec``)."""

    def make(num_envs: int, **kwargs: Any) -> EC2CVectorEnv:
        return EC2CVectorEnv(env_class, num_envs, **kwargs)

    make.__name__ = f"make_vector_{env_class.__name__}"
    return make
