"""The vector env: N simulations of one task on ``mujoco.batch.Batch`` and the batched Rust core.

``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` builds an
:class:`EC2CVectorEnv` for every registered id. Environment ``i`` is bit-identical to a single
env made with ``gym.make(id, ...)``, reset with seed ``seed + i`` and given row ``i`` of every
action (tested for every id), through resets and autoresets. A step makes one batched call each
for the IK, the physics, the observation and the compiled task hooks, with no Python loop over
environments; observations and infos are batched the Gymnasium way. Cameras render environment
by environment, bit-identical to a single env's (:mod:`ec2c_gym.envs.vector_cameras`). Autoreset
is Gymnasium's ``NEXT_STEP`` (default) or ``SAME_STEP`` (``info["final_obs"]`` /
``info["final_info"]``); another mode raises ``ValueError``. :meth:`EC2CVectorEnv.reset_rows`
resets some environments with their seeds. :meth:`EC2CVectorEnv.row_view` is a read-only task
view of environment ``i`` for the scripted operators (row ``i`` of the batch, its episode's
record and seed, read live), so that an operator drives it as it drives a single env: the
recorder's ``num_envs`` runs on it. How a step and a reset work: ``docs/vector.md``.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from mujoco import batch as mjbatch

from ec2c_gym import _core
from ec2c_gym.envs.base import EC2CEnv, as_slice
from ec2c_gym.envs.scene import as_action
from ec2c_gym.envs.state import copy_tree
from ec2c_gym.envs.vector_cameras import RowCameras
from ec2c_gym.envs.views import ROW_FIELDS, BatchRow, RowEpisode, RowView
from ec2c_gym.robot.checks import check_int
from ec2c_gym.tasks.base import HOOK_FIELDS
from ec2c_gym.tasks.hidden import MODEL_FIELDS as HIDDEN_FIELDS

#: Model fields an episode may change (masses, controller settings, hidden contact
#: parameters): per simulation.
_EPISODE_MODEL_FIELDS = (
    "body_mass",
    "body_inertia",
    "body_gravcomp",
    "actuator_gainprm",
    "actuator_biasprm",
    "actuator_delay",
    *HIDDEN_FIELDS,
)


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
            per-environment settings go through ``reset(options=...)``). Cameras are
            rendered environment by environment (:mod:`ec2c_gym.envs.vector_cameras`);
            ``render_mode`` is not supported here.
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
        if env_kwargs.get("render_mode"):
            raise ValueError("the vector env has no render_mode: watch a single env")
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
        self._action_shape = (n, *scratch.action_space.shape)
        self.observation_space = batch_space(scratch.observation_space, n)
        self.task, self.scene = scratch.task, scratch.scene
        self.reward = scratch.reward
        self.info_schema = scratch.info_schema
        self.n_arms = scratch.n_arms
        self.control_dt = scratch.control_dt

        model = scratch.model
        self.model = model
        self.batch = mjbatch.Batch(model, nsim=n, nthread=threads)
        self._arrays = {name: self.batch.bind(name) for name in ROW_FIELDS}
        self._qpos = self._arrays["qpos"]
        self._ctrl = self._arrays["ctrl"]
        self._rows = [BatchRow(self._arrays, i) for i in range(n)]
        self._hook_fields = tuple(self._arrays[name] for name in HOOK_FIELDS)
        # The task records of the N environments: rows of these, seen through fixed views.
        first = scratch.task.new_record()
        self._params = np.zeros((n, first.params.size))
        self._live = np.zeros((n, first.live.size))
        self._records = [first.view(self._params[i], self._live[i]) for i in range(n)]
        self._template = {name: getattr(model, name).copy() for name in _EPISODE_MODEL_FIELDS}
        self._expanded: dict[str, np.ndarray] = {}
        self._episode_sig: list[Any] = [None] * n
        self._stacks = _core.ArmStackBatch(scratch.get_state().stack, n)
        self._ctrl_idx = as_slice(self.scene.ctrl_idx)
        self._episodes = [RowEpisode() for _ in range(n)]
        self._views = [
            RowView(self.task, scratch.arms, scratch.control_dt, row, episode)
            for row, episode in zip(self._rows, self._episodes, strict=True)
        ]
        # Every episode's noise table has the same length: one (N, ticks, dim) array.
        self._noise = np.zeros((n, scratch.noise_ticks, self.task.task_state_dim))
        self._calibration = np.zeros((n, *self.task.calibration_std.shape))
        self._tcp_sites = np.array([a.tcp_site for a in self.scene.arms], dtype=np.int64)
        self._encoder_adr = np.array(self.scene.qpos_layout[0], dtype=np.int64)
        self._encoder_noise = np.zeros((n, scratch.noise_ticks, len(self._encoder_adr)))
        self._env_rows = np.arange(n)
        self._every_row = np.ones(n, dtype=bool)
        self._ticks = np.zeros(n, dtype=np.int64)
        self._steps = np.zeros(n, dtype=np.int64)
        self._fresh_stacks: dict[int, Any] = {}
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._warnings_seen = np.zeros(n, dtype=np.int64)
        self._done = np.zeros(n, dtype=bool)
        self._last_obs: dict[str, np.ndarray] | None = None
        self._last_info: dict[str, Any] = {}
        # Seeded once, so that a row's first unseeded reset draws from a fixed generator.
        scratch.reset(seed=0)
        self._obs_keys = list(scratch.observation_space.spaces)
        self._has_task_state = scratch.obs_config.task_state
        self._cameras = RowCameras(scratch, self.batch, n) if scratch.obs_config.cameras else None

    # ------------------------------------------------------------------ resets
    def _reset_one(
        self, i: int, seed: int | None, options: dict[str, Any] | None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Environment ``i``'s reset, run by the scratch env and copied into row ``i``."""
        s = self._scratch
        rng = self._rngs[i]
        if seed is not None or rng is None:
            obs, info = s.reset(seed=seed, options=options)
        else:
            s.np_random = rng  # this environment's generator continues
            obs, info = s.reset(options=options)
        self._rngs[i] = s.np_random
        st = s.get_state()
        assert st.record is not None  # the scratch was just reset
        masses = self.scene.episode_masses(st.record, st.controller, st.hidden)
        self._load_episode_model(i, (st.controller, st.hidden, tuple(sorted(masses.items()))))
        self.batch.state[i] = st.physics
        # The state does not hold what the reset's forward pass computed (body and site poses,
        # sensors); the row's own forward pass does, so the row reads as its single env.
        self.batch.forward([i])
        self.batch.warning[i, :, 0] = s.data.warning.lastinfo
        self.batch.warning[i, :, 1] = s.data.warning.number
        self._warnings_seen[i] = int(s.data.warning.number.sum())
        self._stacks.set(i, st.stack)
        self._fresh_stacks[i] = st.stack
        self._params[i], self._live[i] = st.record.params, st.record.live
        episode = self._episodes[i]
        episode.record, episode.controller, episode.hidden, episode.seed = (
            self._records[i],
            st.controller,
            st.hidden,
            s.np_random_seed,
        )
        self._noise[i], self._ticks[i] = st.noise, 0
        self._calibration[i] = st.calibration
        self._encoder_noise[i] = st.encoder_noise
        self._steps[i] = 0
        if self._cameras is not None:
            self._cameras.reset_row(i, obs["images"], s.episode_remount)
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
        results = {i: self._reset_one(i, seeds[i], opts) for i in np.flatnonzero(mask).tolist()}
        self._done[mask] = False
        self._fresh_stacks.clear()  # only a step's autoresets put fresh stacks back
        infos = [
            results[i][1] if i in results else self.row_info(self._last_info, i) for i in range(n)
        ]
        obs = self._gather_obs(results, previous=self._last_obs)
        self._last_obs, self._last_info = obs, self.info_schema.stack(infos)
        return obs, copy_tree(self._last_info)

    def reset_rows(self, seeds: dict[int, int]) -> tuple[dict[str, Any], dict[str, Any]]:
        """Reset environments ``i`` with seeds ``seeds[i]`` only (the others keep running):
        :meth:`reset` with those seeds and a ``reset_mask``."""
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[list(seeds)] = True
        now = [seeds.get(i) for i in range(self.num_envs)]
        return self.reset(seed=now, options={"reset_mask": mask})

    # ------------------------------------------------------------------ step
    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, Any], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._last_obs is None:
            raise RuntimeError("call reset() before step()")
        actions = as_action(actions, self._action_shape, "actions")
        next_step = self.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        resetting = self._done.copy() if next_step else np.zeros(self.num_envs, dtype=bool)
        any_reset = bool(resetting.any())
        reset_results = (
            {i: self._reset_one(i, None, None) for i in np.flatnonzero(resetting).tolist()}
            if any_reset
            else {}
        )
        out, clipped, ik_ok, unstable = self._advance(actions, resetting, any_reset)
        any_unstable = bool(unstable.any())
        if any_reset or any_unstable:
            ok = ~(resetting | unstable)
            hooks = self._run_hooks(np.flatnonzero(ok))
        else:
            ok, hooks = self._every_row, self._run_hooks(self._env_rows)
        rewards, success, task_states = hooks.reward, hooks.success, hooks.state
        info = self._step_info(out, clipped, ik_ok, unstable, hooks)
        terminated = (success & self.task.terminate_on_success) | hooks.failed
        truncated = unstable | (ok & ~terminated & (self._steps >= self._limit))
        if self._cameras is not None:
            self._cameras.render(self._cameras.due(ok, self._ticks), self._records)
        obs = self._batched_obs(out, task_states)
        if any_unstable:
            self._repeat_last(np.flatnonzero(unstable), obs, info)
        for i, (r_obs, r_info) in reset_results.items():
            self._set_row(obs, info, i, r_obs, r_info)
        ended = terminated | truncated
        if self.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP and ended.any():
            info["final_obs"] = copy_tree(obs)
            info["final_info"] = copy_tree(info)
            info["_final_obs"] = info["_final_info"] = ended
            for i in np.flatnonzero(ended).tolist():
                self._set_row(obs, info, i, *self._reset_one(i, None, None))
            # These resets came after the batched calls: their stacks are already in place,
            # and the next step's observation must not put them back over its own.
            self._fresh_stacks.clear()
            ended = np.zeros_like(ended)
        self._done = ended
        self._last_obs, self._last_info = obs, info
        return obs, rewards, terminated, truncated, info

    def _advance(self, actions: np.ndarray, resetting: np.ndarray, any_reset: bool) -> tuple:
        """The batched robot stack and physics: IK, one ``Batch.step``, FK and histories.

        A resetting environment neither takes a command nor steps: it keeps its reset state,
        and its fresh stack is put back after the batched calls.
        """
        stacks = self._stacks
        if any_reset:
            actions = np.where(resetting[:, None], stacks.current()["command_now"], actions)
        cmd = stacks.command(actions)
        clipped, ik_ok = np.asarray(cmd.clipped), np.asarray(cmd.ik_converged)
        ctrl = self.scene.ctrl_values(cmd.joint_targets, cmd.gripper_targets)
        if any_reset:
            ctrl[resetting] = self._ctrl[resetting][:, self._ctrl_idx]
        self._ctrl[:, self._ctrl_idx] = ctrl
        if any_reset:
            live = ~resetting
            if live.any():
                self.batch.step(np.flatnonzero(live), nstep=self.scene.n_substeps)
            self._ticks += live
            self._steps += live
        else:
            live = self._every_row
            self.batch.step(nstep=self.scene.n_substeps)
            self._ticks += 1
            self._steps += 1
        seen = self.batch.warning[:, :, 1].sum(axis=1)
        unstable = live & (seen != self._warnings_seen)
        self._warnings_seen[:] = seen
        qpos = self._qpos
        if any_reset or unstable.any():
            # MuJoCo resets an unstable simulation itself; a finite stand-in keeps the
            # batched call valid, and those rows repeat their last observation.
            qpos = qpos.copy()
            qpos[unstable | resetting] = self.model.qpos0
        noise = self._encoder_noise[self._env_rows, self._ticks % self._encoder_noise.shape[1]]
        out = stacks.observe_qpos(qpos, noise)
        for i, stack in self._fresh_stacks.items():
            stacks.set(i, stack)
        self._fresh_stacks.clear()
        return out, clipped, ik_ok, unstable

    def _run_hooks(self, ids: np.ndarray) -> _core.TickResult:
        """The compiled task hooks of environments ``ids``, one call (``TaskHooks.tick``).

        The other environments' rewards, flags and task states are 0: their rows are reset
        or repeat their last observation.
        """
        return self.task.hooks.tick(
            self._hook_fields,
            self._arrays["eq_active"],
            self._params,
            self._live,
            ids=ids,
            update=True,
            weights=self.reward.weights,
            noise=self._noise,
            ticks=self._ticks,
            calibration=self._calibration,
        )

    def _repeat_last(self, ids: np.ndarray, obs: dict[str, Any], info: dict[str, Any]) -> None:
        """Never hand out the non-finite state: repeat the last valid observation."""
        rows, last_obs = ids.tolist(), self._last_obs
        assert last_obs is not None  # a step follows a reset
        for i in rows:
            _set_row_of(obs, i, self.row_obs(last_obs, i))
        self.info_schema.hold_rows(info, self._last_info, rows)

    # ------------------------------------------------------------------ assembly
    def _batched_obs(self, out: dict[str, np.ndarray], task_states: np.ndarray) -> dict[str, Any]:
        obs: dict[str, Any] = {
            k: task_states if k == "task_state" else out[k] for k in self._obs_keys if k != "images"
        }
        if self._cameras is not None:
            obs["images"] = self._cameras.observation()
        return obs

    def _gather_obs(
        self, results: dict[int, tuple[dict[str, Any], dict[str, Any]]], previous: Any
    ) -> dict[str, Any]:
        obs: dict[str, Any] = {}
        if self._cameras is not None:  # the reset rows' frames are in place
            obs["images"] = self._cameras.observation()
        for key in self._obs_keys:
            if key == "images":
                continue
            space = self.observation_space[key]  # type: ignore[index]  # a batched Dict
            arr = (
                np.zeros(space.shape, dtype=space.dtype)
                if previous is None
                else previous[key].copy()
            )
            for i, (o, _) in results.items():
                arr[i] = o[key]
            obs[key] = arr
        return obs

    def _step_info(
        self,
        out: dict[str, np.ndarray],
        clipped: np.ndarray,
        ik_ok: np.ndarray,
        unstable: np.ndarray,
        hooks: _core.TickResult,
    ) -> dict[str, Any]:
        """This step's batched info from the stack's and the hooks' outputs."""
        return self.info_schema.batched(
            command=out["command_now"],
            execution=out["execution_now"],
            mismatch=out["mismatch"],
            tcp_wrench=hooks.wrench,
            tcp_position=self._arrays["site_xpos"][:, self._tcp_sites].reshape(self.num_envs, -1),
            stages=hooks.stages,
            is_success=hooks.success,
            command_clipped=clipped,
            ik_converged=ik_ok,
            physics_unstable=unstable,
            terms=hooks.weighted,
        )

    def _set_row(self, obs: dict, info: dict, i: int, r_obs: dict, r_info: dict) -> None:
        """Write one environment's single-env observation and info into the batched ones."""
        _set_row_of(obs, i, r_obs)
        self.info_schema.set_row(info, i, r_info)

    def row_view(self, i: int) -> RowView:
        """Environment ``i`` as a task view (:class:`~ec2c_gym.tasks.view.TaskView`): row ``i``
        of the batch, its episode's record and seed, read live; for scripted operators."""
        return self._views[check_int("i", i, 0, self.num_envs - 1)]

    def row_episode(self, i: int) -> RowEpisode:
        """What environment ``i``'s current episode was reset with (record, controller, hidden
        parameters, seed)."""
        return self._episodes[check_int("i", i, 0, self.num_envs - 1)]

    @property
    def single_env(self) -> EC2CEnv:
        """A single env of the same task and settings (the one the resets run on); its
        ``control_dt``, spaces and task are those of every environment here."""
        return self._scratch

    def row_obs(self, obs: dict[str, Any], i: int) -> dict[str, Any]:
        """Environment ``i``'s observation as the single env gives it (copies)."""
        return {
            key: {c: v[i].copy() for c, v in value.items()}
            if isinstance(value, dict)
            else value[i].copy()
            for key, value in obs.items()
        }

    def row_info(self, info: dict, i: int) -> dict[str, Any]:
        """Environment ``i``'s info as the single env gives it."""
        return self.info_schema.row(info, i)

    def close_extras(self, **kwargs: Any) -> None:
        self._scratch.close()


def _set_row_of(obs: dict[str, Any], i: int, row: dict[str, Any]) -> None:
    """Row ``i`` of the batched ``obs`` (its camera images included) set to ``row``'s."""
    for key, value in obs.items():
        if isinstance(value, dict):
            for camera, frames in value.items():
                frames[i] = row[key][camera]
        else:
            value[i] = row[key]


def vector_entry_point(env_class: type[EC2CEnv]):
    """The ``vector_entry_point`` of one registered id (for ``gym.make_vec``)."""

    def make(num_envs: int, **kwargs: Any) -> EC2CVectorEnv:
        return EC2CVectorEnv(env_class, num_envs, **kwargs)

    make.__name__ = f"make_vector_{env_class.__name__}"
    return make
