"""The shared base of every EC2C task: arm(s), servo stack, observation variants, safety.

A task subclass supplies its MJCF file, its randomisation (:meth:`EC2CEnv._reset_task`), its
scoring (:meth:`EC2CEnv._evaluate`) and its task-state vector (:meth:`EC2CEnv._task_state`).
Everything else (action handling, the Rust task-space stack, observations, ``info``, rendering,
fault handling) lives here, so every task behaves the same way.
"""

from __future__ import annotations

import logging
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from ec2c_gym import _core
from ec2c_gym.config import CONTROL_DT_S, ControllerConfig, ObservationConfig
from ec2c_gym.constants import (
    CTRL_HISTORY_SAMPLES,
    MJCF_DIR,
    POSE_OBS_HIGH,
    POSE_OBS_LOW,
    WORKSPACE_HIGH,
    WORKSPACE_LOW,
    WRENCH_DIM,
)
from ec2c_gym.robot import Arm

logger = logging.getLogger(__name__)


class EC2CEnv(gym.Env[dict[str, Any], np.ndarray]):
    """Base class; see the task classes for the Gymnasium-style documentation."""

    metadata: ClassVar[dict[str, Any]] = {  # type: ignore[misc]
        "render_modes": ["rgb_array"],
        "render_fps": round(1.0 / CONTROL_DT_S),
    }

    #: MJCF file of the task, relative to the package's ``assets/mjcf`` folder.
    xml_file: ClassVar[str]
    #: Name prefix of each arm in the scene, in action order.
    arm_prefixes: ClassVar[tuple[str, ...]] = ("",)
    #: Length of the task-state vector.
    task_state_dim: ClassVar[int]
    #: Nominal episode length (s): the registered time limit.
    episode_s: ClassVar[float]
    #: End the episode (terminated) once the task is solved.
    terminate_on_success: ClassVar[bool] = True

    def __init__(
        self,
        *,
        obs_mode: str = "EC",
        obs_history: int = 1,
        cameras: tuple[str, ...] | list[str] = (),
        image_size: tuple[int, int] = (96, 96),
        task_state: bool = True,
        gain_scale: float = 1.0,
        gravcomp_scale: float = 0.9,
        command_delay: float = 0.03,
        payload_mass: float = 0.0,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 640),
        render_camera: str = "overview",
    ) -> None:
        self.obs_config = ObservationConfig(
            obs_mode=obs_mode,
            obs_history=obs_history,
            cameras=tuple(cameras),
            image_size=tuple(image_size),  # type: ignore[arg-type]
            task_state=task_state,
        )
        self.controller = ControllerConfig(
            gain_scale=gain_scale,
            gravcomp_scale=gravcomp_scale,
            command_delay=command_delay,
            payload_mass=payload_mass,
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self._render_size = tuple(render_size)
        self._render_camera = render_camera

        self.model = self._load_model()
        self.data = mujoco.MjData(self.model)
        self.control_dt = CONTROL_DT_S
        nstep = CONTROL_DT_S / self.model.opt.timestep
        if abs(nstep - round(nstep)) > 1e-9:
            raise ValueError(
                f"{self.xml_file}: control period {CONTROL_DT_S} s is not a whole multiple "
                f"of the physics timestep {self.model.opt.timestep} s"
            )
        self.n_substeps = round(nstep)
        for cam in (*self.obs_config.cameras, render_camera):
            if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, cam) < 0:
                raise ValueError(f"{self.xml_file} has no camera named {cam!r}")

        self.arms = [Arm(self.model, p) for p in self.arm_prefixes]
        for arm in self.arms:
            arm.apply_controller(self.model, self.controller)
        self._configure_task()
        mujoco.mj_setConst(self.model, self.data)
        self._home_key = self.model.key("home").id

        n = len(self.arms)
        self.n_arms = n
        self._ctrl_idx = np.concatenate([a.actuators for a in self.arms])
        self._q_idx = as_slice(np.concatenate([a.qpos_adr for a in self.arms]))
        self._finger_idx = np.stack([a.finger_qpos_adr for a in self.arms])
        self._ctrl_idx_fast = as_slice(self._ctrl_idx)
        self._stack = _core.ArmStack(
            [a.kinematics for a in self.arms],
            self.obs_config.obs_history,
            self.obs_config.obs_mode,
            np.tile(WORKSPACE_LOW, n),
            np.tile(WORKSPACE_HIGH, n),
            # Warm-started IK only: a retry from other seeds could jump to another IK branch,
            # which a real servo would execute as a violent motion. An unreachable command gets
            # the best effort near the current configuration (info["ik_converged"] False).
            ik_max_seeds=0,
        )
        self._stack.set_qpos_layout(
            [int(i) for a in self.arms for i in a.qpos_adr],
            [int(i) for a in self.arms for i in a.finger_qpos_adr],
        )
        self.action_space = spaces.Box(
            np.tile(WORKSPACE_LOW, n), np.tile(WORKSPACE_HIGH, n), dtype=np.float64
        )
        self.observation_space = self._make_observation_space()
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._warnings_seen = 0
        self._needs_reset = True
        self._last_obs: dict[str, Any] | None = None
        self._last_out: dict[str, np.ndarray] | None = None

    @property
    def episode_steps(self) -> int:
        """Control ticks in an episode: the registered limit, else the nominal length."""
        if self.spec is not None and self.spec.max_episode_steps:
            return self.spec.max_episode_steps
        return round(self.episode_s / self.control_dt)

    # ------------------------------------------------------------------ task hooks
    def _load_model(self) -> mujoco.MjModel:
        """Compile the task's scene (once per env)."""
        return mujoco.MjModel.from_xml_path(str(MJCF_DIR / self.xml_file))

    def _configure_task(self) -> None:
        """Apply task keyword arguments to the model once (masses, friction...)."""

    def _reset_task(self, rng: np.random.Generator) -> None:
        """Randomise the scene in place after the home keyframe has been loaded."""
        raise NotImplementedError

    def _after_forward(self) -> None:
        """Cache whatever stays fixed during the episode (reset calls it after mj_forward)."""

    def _evaluate(self) -> tuple[dict[str, bool], bool, float]:
        """Stage flags, success and reward of the current state."""
        raise NotImplementedError

    def _task_state(self) -> np.ndarray:
        """The task-state observation (noisy where the task says so)."""
        raise NotImplementedError

    def _failed(self) -> bool:
        """Whether the task has failed irrecoverably (ends the episode, terminated)."""
        return False

    # ------------------------------------------------------------------ spaces
    def _make_observation_space(self) -> spaces.Dict:
        cfg = self.obs_config
        t, n = cfg.obs_history, self.n_arms
        # Execution is measured (pitch within +-pi/2); command is what was sent, after
        # clipping to the workspace.
        bounds = {
            "execution": (np.tile(POSE_OBS_LOW, n), np.tile(POSE_OBS_HIGH, n)),
            "command": (np.tile(WORKSPACE_LOW, n), np.tile(WORKSPACE_HIGH, n)),
        }
        streams = {"E": ("execution",), "C": ("command",), "EC": ("execution", "command")}
        keys = streams[cfg.obs_mode]
        obs: dict[str, spaces.Space] = {
            key: spaces.Box(
                np.tile(bounds[key][0], (t, 1)), np.tile(bounds[key][1], (t, 1)), dtype=np.float64
            )
            for key in keys
        }
        row_low = np.concatenate([bounds[key][0] for key in keys])
        row_high = np.concatenate([bounds[key][1] for key in keys])
        obs["state"] = spaces.Box(np.tile(row_low, t), np.tile(row_high, t), dtype=np.float64)
        if cfg.task_state:
            # Object poses (m, unit quaternions) in the base frame; objects cannot leave the
            # table's surroundings, so +-5 bounds every entry.
            obs["task_state"] = spaces.Box(
                -5.0, 5.0, shape=(self.task_state_dim,), dtype=np.float64
            )
        if cfg.cameras:
            h, w = cfg.image_size
            obs["images"] = spaces.Dict(
                {c: spaces.Box(0, 255, (h, w, 3), dtype=np.uint8) for c in cfg.cameras}
            )
        return spaces.Dict(obs)

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._home_key)
        self._reset_task(self.np_random)
        # Fill the command-delay buffers with the home command so that the first
        # ``command_delay`` seconds replay it rather than zeros.
        for act in self._ctrl_idx:
            mujoco.mj_initCtrlHistory(
                m, d, int(act), None, np.full((CTRL_HISTORY_SAMPLES, 1), d.ctrl[act])
            )
        mujoco.mj_forward(m, d)
        for arm in self.arms:
            arm.cache_base_frame(d)
        self._after_forward()
        self._warnings_seen = int(d.warning.number.sum())
        q, grip = self._measured()
        self._stack.reset(q, grip)
        out = self._stack.current()  # reset filled the window; nothing is pushed twice
        self._needs_reset = False
        stages, success, _ = self._evaluate()
        self._last_out = out
        obs = self._observation(out)
        info = self._info(out, stages, success, clipped=False, ik_ok=True, unstable=False)
        return obs, info

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape:
            raise ValueError(
                f"action must have shape {self.action_space.shape} (7 per arm: x, y, z, roll, "
                f"pitch, yaw, gripper_width), got {action.shape}"
            )
        targets, widths, clipped, ik_ok = self._stack.command(action)
        d = self.data
        d.ctrl[self._ctrl_idx_fast] = self._ctrl_values(targets, widths)
        mujoco.mj_step(self.model, d, self.n_substeps)

        unstable = self._physics_unstable()
        if unstable:
            self._needs_reset = True
            logger.warning(
                "%s: physics became unstable at t=%.3f s; episode truncated",
                type(self).__name__,
                d.time,
            )
            # Never hand out the non-finite state: repeat the last valid observation.
            assert self._last_obs is not None and self._last_out is not None
            obs = self._copy_obs(self._last_obs)
            out = {k: v.copy() for k, v in self._last_out.items()}
            info = self._info(out, {}, False, clipped=clipped, ik_ok=ik_ok, unstable=True)
            return obs, 0.0, False, True, info

        out = self._stack.observe_qpos(d.qpos)
        stages, success, reward = self._evaluate()
        self._last_out = out
        terminated = bool(success and self.terminate_on_success) or self._failed()
        if terminated:
            self._needs_reset = True
        obs = self._observation(out)
        info = self._info(out, stages, success, clipped=clipped, ik_ok=ik_ok, unstable=False)
        return obs, reward, terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return self._render_camera_image(self._render_camera, self._render_size)

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    # ------------------------------------------------------------------ internals
    def _ctrl_values(self, targets: np.ndarray, widths: np.ndarray) -> np.ndarray:
        if self.n_arms == 1:
            return self.arms[0].ctrl_values(targets, float(widths[0]))
        return np.concatenate(
            [
                arm.ctrl_values(targets[6 * i : 6 * i + 6], float(widths[i]))
                for i, arm in enumerate(self.arms)
            ]
        )

    def _measured(self) -> tuple[np.ndarray, np.ndarray]:
        qpos = self.data.qpos
        fingers = qpos[self._finger_idx]
        return qpos[self._q_idx], fingers[:, 0] + fingers[:, 1]

    def _physics_unstable(self) -> bool:
        # MuJoCo checks positions, velocities and accelerations for NaN and overflow itself
        # (mj_checkPos/Vel/Acc); it raises a warning and resets the state. A new warning of any
        # kind therefore marks the episode as unstable.
        seen = sum(self.data.warning.number.tolist())  # faster than numpy's sum on 8 ints
        if seen != self._warnings_seen:
            self._warnings_seen = seen
            return True
        return False

    def _observation(self, out: dict[str, np.ndarray]) -> dict[str, Any]:
        cfg = self.obs_config
        obs: dict[str, Any] = {}
        if "E" in cfg.obs_mode:
            obs["execution"] = out["execution"]
        if "C" in cfg.obs_mode:
            obs["command"] = out["command"]
        obs["state"] = out["state"]
        if cfg.task_state:
            obs["task_state"] = self._task_state()
        if cfg.cameras:
            obs["images"] = {c: self._render_camera_image(c, cfg.image_size) for c in cfg.cameras}
        self._last_obs = obs
        return obs

    @staticmethod
    def _copy_obs(obs: dict[str, Any]) -> dict[str, Any]:
        return {
            k: ({kk: vv.copy() for kk, vv in v.items()} if isinstance(v, dict) else v.copy())
            for k, v in obs.items()
        }

    def _info(
        self,
        out: dict[str, np.ndarray],
        stages: dict[str, bool],
        success: bool,
        *,
        clipped: bool,
        ik_ok: bool,
        unstable: bool,
    ) -> dict[str, Any]:
        if unstable:
            wrench = np.zeros(WRENCH_DIM * self.n_arms)
        elif self.n_arms == 1:
            wrench = self.arms[0].tcp_wrench(self.data)
        else:
            wrench = np.concatenate([a.tcp_wrench(self.data) for a in self.arms])
        return {
            "command": out["command_now"],
            "execution": out["execution_now"],
            "mismatch": out["mismatch"],
            "tcp_wrench": wrench,
            "stages": stages,
            "is_success": bool(success),
            "command_clipped": bool(clipped),
            "ik_converged": bool(ik_ok),
            "physics_unstable": unstable,
        }

    def _render_camera_image(self, camera: str, size: tuple[int, int]) -> np.ndarray:
        renderer = self._renderers.get(size)
        if renderer is None:
            renderer = mujoco.Renderer(self.model, height=size[0], width=size[1])
            self._renderers[size] = renderer
        renderer.update_scene(self.data, camera=camera)
        return renderer.render()


def as_slice(index: np.ndarray) -> slice | np.ndarray:
    """A contiguous ascending index array as a slice (numpy indexes slices much faster)."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index
