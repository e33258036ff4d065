"""The single env: one driver of the task layer (:mod:`ec2c_gym.tasks`) over one ``MjData``.

A task subclass of :class:`EC2CEnv` only names its :class:`~ec2c_gym.tasks.base.Task` and
documents it. Everything else (action handling, the Rust task-space stack, observations,
``info``, per-episode settings, the env state, rendering, fault handling) lives here, so every
task behaves the same way.
"""

from __future__ import annotations

import dataclasses
import logging
import weakref
from typing import Any, ClassVar, cast

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from ec2c_gym import _core
from ec2c_gym.envs.info import InfoSchema
from ec2c_gym.envs.scene import Scene, as_action
from ec2c_gym.envs.state import PHYSICS_STATE, EnvState, copy_tree
from ec2c_gym.envs.viewer import LiveView, check_display, overlay
from ec2c_gym.envs.visual import VisualScene
from ec2c_gym.robot.checks import check_image_size
from ec2c_gym.robot.config import CONTROL_DT_S, ControllerConfig, ObservationConfig, ObsMode
from ec2c_gym.robot.constants import (
    CTRL_HISTORY_SAMPLES,
    ENCODER_NOISE_RAD,
    ENCODER_RESOLUTION_RAD,
    JOINT_VELOCITY_LIMITS_RAD_S,
    WORKSPACE_HIGH,
    WORKSPACE_LOW,
)
from ec2c_gym.tasks.base import Evaluation, Task, TaskRecord, hook_fields
from ec2c_gym.tasks.hidden import HiddenDraw
from ec2c_gym.tasks.perception import draw
from ec2c_gym.tasks.reward import Reward

logger = logging.getLogger(__name__)


def _close_all(renderers: dict) -> None:
    for r in renderers.values():
        r.close()
    renderers.clear()


class EC2CEnv(gym.Env[dict[str, Any], np.ndarray]):
    """Base class; see the task classes for the Gymnasium-style documentation.

    An env is the :class:`~ec2c_gym.tasks.view.TaskView` of its own episode (``task``, ``data``,
    ``record``, ``arms``, ``control_dt``, ``np_random_seed``): a scripted operator reads it.
    """

    metadata: ClassVar[dict[str, Any]] = {  # type: ignore[misc]
        "render_modes": ["rgb_array", "human"],
        "render_fps": round(1.0 / CONTROL_DT_S),
    }

    #: The task class this env drives.
    task_class: ClassVar[type[Task]]
    action_space: spaces.Box
    observation_space: spaces.Dict

    def __init__(
        self,
        task: Task | None = None,
        *,
        obs_mode: str = "EC",
        obs_history: int = 1,
        history_stride: int = 1,
        cameras: tuple[str, ...] | list[str] = (),
        image_size: tuple[int, int] = (96, 96),
        camera_every: int = 1,
        visual_condition: str = "A1",
        task_state: bool = True,
        perception: str = "camera",
        encoder_resolution: float = ENCODER_RESOLUTION_RAD,
        encoder_noise: float = ENCODER_NOISE_RAD,
        gain_scale: float = 1.0,
        gravcomp_scale: float = 0.9,
        command_delay: float = 0.03,
        payload_mass: float = 0.0,
        payload_range: tuple[float, float] | None = None,
        contact_variation: float = 1.0,
        reward_weights: dict[str, float] | None = None,
        sparse_reward: bool = False,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 640),
        render_camera: str | None = None,
        **task_kwargs: Any,
    ) -> None:
        if task is None:
            task = self.task_class(**task_kwargs)
        elif task_kwargs:
            raise TypeError(f"unexpected keyword arguments {sorted(task_kwargs)} with a task")
        self._settings = {
            "obs_mode": obs_mode,
            "obs_history": obs_history,
            "history_stride": history_stride,
            "cameras": cameras,
            "image_size": image_size,
            "camera_every": camera_every,
            "visual_condition": visual_condition,
            "task_state": task_state,
            "perception": perception,
            "encoder_resolution": encoder_resolution,
            "encoder_noise": encoder_noise,
            "gain_scale": gain_scale,
            "gravcomp_scale": gravcomp_scale,
            "command_delay": command_delay,
            "payload_mass": payload_mass,
            "payload_range": payload_range,
            "contact_variation": contact_variation,
            "reward_weights": reward_weights,
            "sparse_reward": sparse_reward,
            "render_mode": render_mode,
            "render_size": render_size,
            "render_camera": render_camera,
        }
        self.task = task
        self.obs_config = ObservationConfig(**_fields_of(ObservationConfig, self._settings))
        self.controller = ControllerConfig(**_fields_of(ControllerConfig, self._settings))
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        if render_mode == "human":
            check_display()
        self.reward = Reward.for_task(task.reward_weights, reward_weights, sparse_reward)
        self.render_mode = render_mode
        #: MuJoCo's passive viewer under ``render_mode="human"`` (opened at the first reset).
        self._view: LiveView | None = None
        self._render_size = check_image_size("render_size", render_size)
        self._render_camera = render_camera or task.overview_camera

        scene = self.scene = Scene(task, self.controller, payload_range, contact_variation)
        scene.check_cameras((*self.obs_config.cameras, self._render_camera))
        self.model = scene.model
        self.visual = VisualScene(
            self.model, self.obs_config.visual_condition, self.obs_config.cameras
        )
        self.data = mujoco.MjData(self.model)
        self._const_data = mujoco.MjData(self.model)  # scratch for mj_setConst
        mujoco.mj_setConst(self.model, self.data)
        self.control_dt = CONTROL_DT_S
        self.n_substeps = scene.n_substeps
        self.arms = scene.arms
        self.n_arms = n = scene.n_arms
        self.info_schema = InfoSchema(task.stage_names, self.reward.info_keys, n)
        self._ctrl_idx = as_slice(scene.ctrl_idx)
        self._stack = self._make_stack()
        self.action_space = scene.action_space()
        self.observation_space = scene.observation_space(self.obs_config)
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        # Close the GL contexts before interpreter shutdown tears their libraries down.
        self._finalizer = weakref.finalize(self, _close_all, self._renderers)
        self._init_episode_state()

    def _make_stack(self) -> _core.ArmStack:
        """The Rust robot stack of this env's arms and observation settings."""
        n, cfg = self.n_arms, self.obs_config
        stack = _core.ArmStack(
            [a.kinematics for a in self.arms],
            cfg.obs_history,
            cast(ObsMode, cfg.obs_mode),  # checked by ObservationConfig
            np.tile(WORKSPACE_LOW, n),
            np.tile(WORKSPACE_HIGH, n),
            # Warm-started IK only: a retry from other seeds could jump to another IK branch,
            # which a real servo would execute as a violent motion. An unreachable command gets
            # the best effort near the current configuration (info["ik_converged"] False).
            ik_max_seeds=0,
            history_stride=cfg.history_stride,
        )
        stack.set_qpos_layout(*self.scene.qpos_layout)
        stack.set_encoder_resolution(cfg.encoder_resolution)
        stack.set_joint_velocity_limits(np.tile(JOINT_VELOCITY_LIMITS_RAD_S, n), CONTROL_DT_S)
        return stack

    def _init_episode_state(self) -> None:
        """The per-episode fields before the first reset."""
        task, scene = self.task, self.scene
        self._frames: dict[str, np.ndarray] = {}
        self._applied: tuple[ControllerConfig, HiddenDraw | None] = (self.controller, None)
        self._masses: dict[int, float] = {}
        self._record: TaskRecord | None = None
        self.episode_controller = self.controller
        #: The episode's hidden contact parameters (None: nominal; see :attr:`hidden_params`).
        self.episode_hidden: HiddenDraw | None = None
        #: The observation cameras' remount this episode (None: as modelled; ``envs.visual``).
        self.episode_remount: np.ndarray | None = None
        self._noise: np.ndarray = np.zeros((1, task.task_state_dim))
        self._calibration: np.ndarray = np.zeros_like(task.calibration_std)
        self._tcp_sites = np.array([a.tcp_site for a in self.arms], dtype=np.int64)
        self._encoder_adr = np.array(scene.qpos_layout[0], dtype=np.int64)
        self._encoder_noise: np.ndarray = np.zeros((1, len(self._encoder_adr)))
        self._tick = 0
        # The compiled task hooks read the MjData through these views (one row each).
        self._hook_fields = hook_fields(self.data)
        self._hook_eq = self.data.eq_active[None]
        self._hook_tick = np.zeros(1, dtype=np.int64)
        self._warnings_seen = 0
        self._needs_reset = True
        self._last: tuple[dict[str, Any], dict[str, Any]] | None = None

    @property
    def record(self) -> TaskRecord:
        """The episode's task record (``RuntimeError`` before the first reset)."""
        if self._record is None:
            raise RuntimeError("the env has not been reset yet")
        return self._record

    @property
    def episode_steps(self) -> int:
        """Control ticks in an episode: the registered limit, else the nominal length."""
        if self.spec is not None and self.spec.max_episode_steps:
            return self.spec.max_episode_steps
        return round(self.task.episode_s / self.control_dt)

    @property
    def noise_ticks(self) -> int:
        """Rows of the per-episode perception-noise table: the task's nominal episode plus its
        reset, whatever time limit wraps the env (longer episodes wrap around)."""
        return round(self.task.episode_s / self.control_dt) + 1

    def fork(self, **overrides: Any) -> EC2CEnv:
        """A new env of the same task and settings (``overrides`` replace settings), unreset.

        Bring it to this env's state with ``fork.set_state(env.get_state())``.
        """
        env = type(self).__new__(type(self))
        EC2CEnv.__init__(env, self.task, **{**self._settings, **overrides})
        env.spec = self.spec
        return env

    # ------------------------------------------------------------------ episode settings
    def _apply_episode_model(
        self, record: TaskRecord, controller: ControllerConfig, hidden: HiddenDraw | None
    ) -> None:
        """Write the episode's controller, hidden parameters and masses into the model (from
        nominal values)."""
        m, scene = self.model, self.scene
        changed = False
        if (controller, hidden) != self._applied:
            for arm, cfg in zip(
                self.arms, scene.hidden.arm_controllers(controller, hidden), strict=True
            ):
                arm.apply_controller(m, cfg)
            scene.hidden.apply(m, hidden)
            self._applied = (controller, hidden)
            changed = True
        masses = scene.episode_masses(record, controller, hidden)
        if masses != self._masses:
            for body, mass in masses.items():
                scene.set_body_mass(m, body, mass)
            self._masses = masses
            changed = True
        if changed:
            # Derived constants (inverse weights that scale contact softness, subtree masses)
            # follow the new masses, so a heavy box rests on the belt as a light one does.
            mujoco.mj_setConst(m, self._const_data)

    def set_payload(self, payload_mass: float) -> None:
        """Swap the wrist payload mid-episode (kg; picking up a tool): the next step feels it."""
        if self._needs_reset or self._record is None:
            raise RuntimeError("call reset() before set_payload()")
        cfg = dataclasses.replace(self.episode_controller, payload_mass=payload_mass)
        self._apply_episode_model(self._record, cfg, self.episode_hidden)
        self.episode_controller = cfg

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode. ``options`` (see :attr:`reset_options`) set this episode only."""
        opts = self.scene.check_options(options)
        super().reset(seed=seed)
        m, d, task, rng = self.model, self.data, self.task, self.np_random
        mujoco.mj_resetDataKeyframe(m, d, self.scene.home_key)
        record = task.reset(d, rng, opts)
        # The cameras' jitter and calibration errors, then the encoders' noise, come before the
        # controller's draws, so a payload drawn from a range leaves the observation noise as it
        # is; the exact modes draw them all the same, so the generator's stream never changes.
        self._noise, self._calibration = draw(task.view, self.noise_ticks, rng)
        if self.obs_config.perception == "exact":
            self._noise[:] = 0.0
            self._calibration[:] = 0.0
        self._encoder_noise = rng.standard_normal((self.noise_ticks, len(self._encoder_adr)))
        self._encoder_noise *= self.obs_config.encoder_noise
        self._tick = 0
        controller = self.scene.episode_controller(opts, rng)
        hidden = self.scene.episode_hidden(opts, rng)
        self.episode_remount = self.visual.draw(rng)  # the last draw, and only under A2
        self._apply_episode_model(record, controller, hidden)
        self.episode_controller, self.episode_hidden = controller, hidden
        self._record = record
        # Fill the command-delay buffers with the home command so that the first
        # ``command_delay`` seconds replay it rather than zeros.
        for act in self.scene.ctrl_idx:
            mujoco.mj_initCtrlHistory(
                m, d, int(act), None, np.full((CTRL_HISTORY_SAMPLES, 1), d.ctrl[act])
            )
        mujoco.mj_forward(m, d)
        task.after_forward(d, record)
        hooks = self._run_hooks()
        task.apply_visuals(m, record)
        self._warnings_seen = int(d.warning.number.sum())
        self._stack.reset_qpos(d.qpos, self._encoder_row())
        out = self._stack.current()  # reset filled the window; nothing is pushed twice
        self._needs_reset = False
        obs = self._observation(out, hooks.state[0])
        _, info = self._info(out, hooks, clipped=False, ik_ok=True)
        self._last = (obs, info)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def evaluate(self) -> Evaluation:
        """The task's verdict on the current state (pure: stages, success, reward, failure)."""
        if self._record is None:
            raise RuntimeError("call reset() first")
        return self.task.evaluate(self.data, self._record)

    @property
    def hidden_params(self) -> dict[str, float]:
        """The episode's hidden contact parameters by name: each ``s u`` of
        :mod:`ec2c_gym.tasks.hidden` (a fraction of the nominal for a ``"scale"`` law, the
        parameter's unit for an ``"offset"``); all 0 under ``contact_variation=0``."""
        return self.scene.hidden.as_dict(self.episode_hidden)

    @property
    def reset_options(self) -> dict[str, str]:
        """The ``reset(options=...)`` keys this env understands, with their meaning."""
        return dict(self.scene.reset_options)

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        action = as_action(action, self.action_space.shape)
        cmd = self._stack.command(action)
        clipped, ik_ok = bool(cmd.clipped), bool(cmd.ik_converged)
        d = self.data
        d.ctrl[self._ctrl_idx] = self.scene.ctrl_values(cmd.joint_targets, cmd.gripper_targets)
        mujoco.mj_step(self.model, d, self.n_substeps)
        self._tick += 1

        if self._physics_unstable():
            self._needs_reset = True
            logger.warning(
                "%s: physics became unstable at t=%.3f s; episode truncated",
                type(self).__name__,
                d.time,
            )
            # Never hand out the non-finite state: repeat the last valid observation.
            assert self._last is not None
            last_obs, last_info = self._last
            info = self.info_schema.unstable(last_info, command_clipped=clipped, ik_converged=ik_ok)
            return copy_tree(last_obs), 0.0, False, True, info

        out = self._stack.observe_qpos(d.qpos, self._encoder_row())
        hooks = self._run_hooks()
        success, failed = bool(hooks.success[0]), bool(hooks.failed[0])
        terminated = (success and self.task.terminate_on_success) or failed
        if terminated:
            self._needs_reset = True
        obs = self._observation(out, hooks.state[0])
        reward, info = self._info(out, hooks, clipped=clipped, ik_ok=ik_ok)
        self._last = (obs, info)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the render camera's frame; ``human``: the tick drawn in MuJoCo's
        viewer with its overlay, paced to real time (reset and step call it); else None."""
        if self.render_mode == "rgb_array":
            return self._render_camera_image(self._render_camera, self._render_size)
        if self.render_mode == "human" and self._last is not None:
            if self._view is None:
                self._view = LiveView(self.model, self.data, self.control_dt)
            if self._view.running:
                self._view.draw(*overlay(self.data.time, self._last[1], self.n_arms))
        return None

    def close(self) -> None:
        if self._view is not None:
            self._view.close()
            self._view = None
        _close_all(self._renderers)

    # ------------------------------------------------------------------ env state
    def get_state(self) -> EnvState:
        """A bit-exact snapshot: the MjData's integration state, the task record, the Rust
        stack, the episode's settings, its perception errors, noise position and random
        generator.

        ``env.set_state(state)`` (or a :meth:`fork`'s) then replays exactly as this env would.
        """
        physics = np.empty(mujoco.mj_stateSize(self.model, PHYSICS_STATE))
        mujoco.mj_getState(self.model, self.data, physics, PHYSICS_STATE)
        return EnvState(
            physics=physics,
            record=None if self._record is None else self._record.copy(),
            stack=self._stack.copy(),
            controller=self.episode_controller,
            hidden=self.episode_hidden,
            remount=self.episode_remount,
            noise=self._noise,  # never written after reset: shared, not copied
            calibration=self._calibration,  # likewise
            encoder_noise=self._encoder_noise,  # likewise
            tick=self._tick,
            rng_state=self.np_random.bit_generator.state,
            needs_reset=self._needs_reset,
            last=None if self._last is None else copy_tree(self._last),
        )

    def set_state(self, state: EnvState) -> None:
        """Restore a snapshot from :meth:`get_state` of this env or of one it was forked from."""
        if not isinstance(state, EnvState):
            raise TypeError(f"state must be an EnvState, got {type(state).__name__}")
        shapes = (state.noise.shape[1], state.calibration.shape)
        if state.stack.n_arms != self.n_arms or shapes != (
            self.task.task_state_dim,
            self.task.calibration_std.shape,
        ):
            raise ValueError("state comes from an env of another task")
        m, d = self.model, self.data
        self._record = None if state.record is None else state.record.copy()
        if self._record is not None:
            self._apply_episode_model(self._record, state.controller, state.hidden)
        self.episode_controller, self.episode_hidden = state.controller, state.hidden
        self.episode_remount = state.remount
        mujoco.mj_setState(m, d, state.physics, PHYSICS_STATE)
        mujoco.mj_forward(m, d)
        self._warnings_seen = int(d.warning.number.sum())
        self._stack = state.stack.copy()
        self._noise, self._tick = state.noise, state.tick
        self._calibration = state.calibration
        self._encoder_noise = state.encoder_noise
        self.np_random.bit_generator.state = state.rng_state
        self._needs_reset = state.needs_reset
        self._last = None if state.last is None else copy_tree(state.last)
        self._frames = {}

    def last_step(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """Copies of the latest observation and info (of ``reset`` or ``step``)."""
        if self._last is None:
            raise RuntimeError("call reset() first")
        return copy_tree(self._last)

    # ------------------------------------------------------------------ internals
    def _encoder_row(self) -> np.ndarray:
        """This tick's encoder noise (the Rust stack quantises the joints and adds it)."""
        return self._encoder_noise[self._tick % len(self._encoder_noise)]

    def _physics_unstable(self) -> bool:
        # MuJoCo checks positions, velocities and accelerations for NaN and overflow itself
        # (mj_checkPos/Vel/Acc); it raises a warning and resets the state. A new warning of any
        # kind therefore marks the episode as unstable.
        seen = sum(self.data.warning.number.tolist())  # faster than numpy's sum on 8 ints
        if seen != self._warnings_seen:
            self._warnings_seen = seen
            return True
        return False

    def _run_hooks(self) -> _core.TickResult:
        """The compiled task hooks on this tick: mechanisms, evaluation, the task state as the
        cameras see it, the TCP wrench and the weighted reward (``TaskHooks.tick``)."""
        self._hook_tick[0] = self._tick
        record = self._record
        assert record is not None, "hooks run after reset()"
        return self.task.hooks.tick(
            self._hook_fields,
            self._hook_eq,
            record.params,
            record.live,
            ids=None,
            update=True,
            weights=self.reward.weights,
            noise=self._noise[None],
            ticks=self._hook_tick,
            calibration=self._calibration[None],
        )

    def _observation(self, out: _core.Observation, task_state: np.ndarray) -> dict[str, Any]:
        cfg = self.obs_config
        obs: dict[str, Any] = {}
        if "E" in cfg.obs_mode:
            obs["execution"] = out["execution"]
        if "C" in cfg.obs_mode:
            obs["command"] = out["command"]
        obs["state"] = out["state"]
        if cfg.task_state:
            obs["task_state"] = task_state
        if cfg.cameras:
            if self._tick % cfg.camera_every == 0 or not self._frames:
                self._frames = self.camera_images(self.data, self._record, self.episode_remount)
            obs["images"] = {c: f.copy() for c, f in self._frames.items()}
        return obs

    def camera_images(
        self, data: mujoco.MjData, record: TaskRecord | None, remount: np.ndarray | None
    ) -> dict[str, np.ndarray]:
        """The observation cameras' images of ``data`` (a state of this env's model, its
        kinematics computed), the task's looks from ``record`` and the cameras at ``remount``
        (:meth:`~ec2c_gym.envs.visual.VisualScene.draw`): what the observation shows; the
        vector env renders its rows with it."""
        cfg = self.obs_config
        with self.visual.remounted(self.model, data, remount):
            return {
                c: self._render_camera_image(c, cfg.image_size, data, record) for c in cfg.cameras
            }

    def _info(
        self, out: _core.Observation, hooks: _core.TickResult, *, clipped: bool, ik_ok: bool
    ) -> tuple[float, dict[str, Any]]:
        """The step's reward and info from the stack's and the hooks' outputs."""
        info = self.info_schema.single(
            command=out["command_now"],
            execution=out["execution_now"],
            mismatch=out["mismatch"],
            tcp_wrench=hooks.wrench[0],
            tcp_position=self.data.site_xpos[self._tcp_sites].ravel(),
            stages=hooks.stages[:, 0].tolist(),
            is_success=hooks.success[0],
            command_clipped=clipped,
            ik_converged=ik_ok,
            terms=hooks.weighted[:, 0].tolist(),
        )
        return float(hooks.reward[0]), info

    def _render_camera_image(
        self,
        camera: str,
        size: tuple[int, int],
        data: mujoco.MjData | None = None,
        record: TaskRecord | None = None,
    ) -> np.ndarray:
        renderer = self._renderers.get(size)
        if renderer is None:
            renderer = mujoco.Renderer(self.model, height=size[0], width=size[1])
            self._renderers[size] = renderer
        record = self._record if data is None else record
        if record is not None:
            self.task.apply_visuals(self.model, record)
        renderer.update_scene(self.data if data is None else data, camera=camera)
        return renderer.render()


def _fields_of(config: type, settings: dict[str, Any]) -> dict[str, Any]:
    """The entries of ``settings`` that a config dataclass's fields name."""
    return {f.name: settings[f.name] for f in dataclasses.fields(config)}


def as_slice(index: np.ndarray) -> slice | np.ndarray:
    """A contiguous ascending index array as a slice (numpy indexes slices much faster)."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index
