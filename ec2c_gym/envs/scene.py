"""A task's compiled scene, shared by the single and the vector env.

:class:`Scene` compiles a task's MJCF once, resolves the arms and the task's ids, writes the
controller and the task's fixed masses into the model, and keeps the nominal (XML) values that
every later change starts from (so masses never compound). It also owns the
rules both drivers apply the same way: which ``reset(options=...)`` keys exist, what settings an
episode runs with (:meth:`Scene.episode_controller`), which body masses an episode needs
(:meth:`Scene.episode_masses`), its hidden contact parameters (:meth:`Scene.episode_hidden`) and
the observation and action spaces.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from ec2c_gym.robot.arm import Arm
from ec2c_gym.robot.checks import check_number
from ec2c_gym.robot.config import CONTROL_DT_S, ControllerConfig, ObservationConfig
from ec2c_gym.robot.constants import (
    POSE_OBS_HIGH,
    POSE_OBS_LOW,
    WORKSPACE_HIGH,
    WORKSPACE_LOW,
)
from ec2c_gym.tasks.base import Task, TaskRecord
from ec2c_gym.tasks.hidden import HiddenDraw, HiddenModel, check_variation

#: ``reset(options=...)`` keys every task accepts: per-episode controller settings.
CONTROLLER_OPTIONS: dict[str, str] = {
    "payload_mass": "kg, the wrist payload for this episode",
    "gain_scale": "servo gain scale for this episode",
    "gravcomp_scale": "gravity-compensation fraction for this episode",
    "command_delay": "s, command latency for this episode",
}
#: The ``reset(options=...)`` key of the hidden contact variation's scale for one episode.
VARIATION_OPTION = {
    "contact_variation": "scale of the hidden contact variation for this episode (0 to 2)",
}


def check_payload_range(value: Any) -> tuple[float, float] | None:
    """``None`` or a validated ``(low, high)`` payload range in kg."""
    if value is None:
        return None
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise ValueError(f"payload_range must be None or (low, high) in kg, got {value!r}")
    low = check_number("payload_range[0]", value[0])
    high = check_number("payload_range[1]", value[1])
    if not 0.0 <= low <= high <= 2.0:
        raise ValueError(f"payload_range must satisfy 0 <= low <= high <= 2 kg, got {value!r}")
    return (low, high)


def as_action(action: Any, shape: tuple[int, ...], what: str = "action") -> np.ndarray:
    """``action`` as a float64 array of ``shape``: real numbers only (no bools, complex
    numbers, strings, objects, or masked arrays, whose mask would be dropped), else a
    TypeError; a wrong shape is a ValueError. Non-finite values are the Rust stack's to reject.
    """
    if isinstance(action, np.ma.MaskedArray):
        raise TypeError(f"{what}: masked arrays are not accepted (the mask would be dropped)")
    arr = np.asarray(action)
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{what} must hold real numbers (float or int), got dtype {arr.dtype}")
    if arr.shape != shape:
        raise ValueError(
            f"{what} must have shape {shape} (7 per arm: x, y, z, roll, pitch, yaw, "
            f"gripper_width), got {arr.shape}"
        )
    return arr.astype(np.float64, copy=False)


class Scene:
    """The compiled model of ``task`` with its arms, settings and nominal values."""

    def __init__(
        self,
        task: Task,
        controller: ControllerConfig,
        payload_range: tuple[float, float] | None = None,
        contact_variation: float = 1.0,
    ) -> None:
        self.task = task
        self.controller = controller
        self.payload_range = check_payload_range(payload_range)
        self.contact_variation = check_variation(contact_variation)
        model = task.load_model()
        nstep = CONTROL_DT_S / model.opt.timestep
        if abs(nstep - round(nstep)) > 1e-9:
            raise ValueError(
                f"{task.xml_file}: control period {CONTROL_DT_S} s is not a whole multiple "
                f"of the physics timestep {model.opt.timestep} s"
            )
        self.n_substeps = round(nstep)
        self.model = model
        self.arms = [Arm(model, p) for p in task.arm_prefixes]
        self.n_arms = len(self.arms)
        self.nominal_mass = model.body_mass.copy()
        self.nominal_inertia = model.body_inertia.copy()
        for arm in self.arms:
            mass, inertia = arm.payload_nominal(model)
            self.nominal_mass[arm.payload_body] = mass
            self.nominal_inertia[arm.payload_body] = inertia
        for name, mass in task.static_masses().items():
            self.set_body_mass(model, model.body(name).id, mass)
        for arm in self.arms:
            arm.apply_controller(model, controller)
            self.set_body_mass(model, arm.payload_body, max(controller.payload_mass, 1e-6))
        #: The hidden contact parameters, their nominal values taken after the fixed masses.
        self.hidden = HiddenModel(task.hidden, model, self.arms)
        task.bind(model, self.arms)
        self.home_key = int(model.key("home").id)
        self.ctrl_idx = np.concatenate([a.actuators for a in self.arms])
        self.qpos_layout = (
            [int(i) for a in self.arms for i in a.qpos_adr],
            [int(i) for a in self.arms for i in a.finger_qpos_adr],
        )
        self.reset_options = {**CONTROLLER_OPTIONS, **VARIATION_OPTION, **task.reset_options}

    # ------------------------------------------------------------------ per-episode settings
    def set_body_mass(self, model: mujoco.MjModel, body: int, mass: float) -> None:
        """Set a body's mass from the nominal model, scaling its inertia with it."""
        model.body_mass[body] = mass
        model.body_inertia[body] = self.nominal_inertia[body] * (mass / self.nominal_mass[body])

    def check_options(self, options: Any) -> dict[str, Any]:
        """``options`` as a dict, or TypeError/ValueError naming what is wrong."""
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = sorted(set(options) - set(self.reset_options))
        if unknown:
            known = ", ".join(sorted(self.reset_options))
            raise ValueError(f"unknown reset option(s) {unknown}; known: {known}")
        if "contact_variation" in options:
            check_variation(options["contact_variation"], "options['contact_variation']")
        self.task.check_options(options)
        return options

    def episode_controller(
        self, options: dict[str, Any], rng: np.random.Generator
    ) -> ControllerConfig:
        """The controller an episode runs with: the env's, a drawn payload, then the options.

        The payload is drawn after the task's own draws, so a range leaves the scene of every
        seed as it is.
        """
        changes = {k: options[k] for k in CONTROLLER_OPTIONS if k in options}
        if self.payload_range is not None and "payload_mass" not in changes:
            changes["payload_mass"] = float(rng.uniform(*self.payload_range))
        if not changes:
            return self.controller
        return dataclasses.replace(self.controller, **changes)

    def episode_hidden(
        self, options: dict[str, Any], rng: np.random.Generator
    ) -> HiddenDraw | None:
        """The episode's hidden contact parameters, drawn last (:mod:`ec2c_gym.tasks.hidden`)."""
        scale = options.get("contact_variation", self.contact_variation)
        return self.hidden.draw(rng, float(scale))

    def episode_masses(
        self, record: TaskRecord, controller: ControllerConfig, hidden: HiddenDraw | None
    ) -> dict[int, float]:
        """Body masses (kg, by id) that differ between episodes: the task's, the hidden draw's
        and the payload."""
        masses = {**self.hidden.masses(hidden), **self.task.episode_masses(record)}
        for arm in self.arms:
            masses[arm.payload_body] = max(controller.payload_mass, 1e-6)
        return masses

    # ------------------------------------------------------------------ spaces
    def action_space(self) -> spaces.Box:
        n = self.n_arms
        return spaces.Box(np.tile(WORKSPACE_LOW, n), np.tile(WORKSPACE_HIGH, n), dtype=np.float64)

    def observation_space(self, cfg: ObservationConfig) -> spaces.Dict:
        t, n = cfg.obs_history, self.n_arms
        # Execution is measured (pitch within +-pi/2); command is what was sent, after
        # clipping to the workspace.
        bounds = {
            "execution": (np.tile(POSE_OBS_LOW, n), np.tile(POSE_OBS_HIGH, n)),
            "command": (np.tile(WORKSPACE_LOW, n), np.tile(WORKSPACE_HIGH, n)),
        }
        keys = {"E": ("execution",), "C": ("command",), "EC": ("execution", "command")}[
            cfg.obs_mode
        ]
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
            # Object poses and velocities: nothing bounds a free object by construction, so the
            # space is unbounded, as in Gymnasium's MuJoCo envs.
            obs["task_state"] = spaces.Box(
                -np.inf, np.inf, shape=(self.task.task_state_dim,), dtype=np.float64
            )
        if cfg.cameras:
            h, w = cfg.image_size
            obs["images"] = spaces.Dict(
                {c: spaces.Box(0, 255, (h, w, 3), dtype=np.uint8) for c in cfg.cameras}
            )
        return spaces.Dict(obs)

    def check_cameras(self, names: tuple[str, ...]) -> None:
        for cam in names:
            if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, cam) < 0:
                raise ValueError(f"{self.task.xml_file} has no camera named {cam!r}")

    def ctrl_values(self, targets: np.ndarray, widths: np.ndarray) -> np.ndarray:
        """Actuator targets in :attr:`ctrl_idx` order from the stack's joint and width targets.

        ``targets`` (..., 6 n_arms) and ``widths`` (..., n_arms): each finger takes half the
        width (the gripper-width rule's one owner is :meth:`ec2c_gym.robot.arm.Arm.finger_targets`).
        """
        parts = []
        for i, arm in enumerate(self.arms):
            parts.append(targets[..., 6 * i : 6 * i + 6])
            parts.append(arm.finger_targets(widths[..., i : i + 1]))
        return np.concatenate(parts, axis=-1)
