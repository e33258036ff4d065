"""The task layer: what a task is, independent of the env that drives it.

A :class:`Task` is configuration (its keyword arguments, validated once) plus ids resolved
once against the compiled model (:meth:`Task.bind`). It keeps no per-episode state: every
hook receives the simulation state it works on and the episode's :class:`TaskRecord`:

* ``reset(data, rng, options) -> record``: randomise the scene in place after the home
  keyframe has been loaded (``data`` is an ``MjData`` or one row of a ``mujoco.batch.Batch``;
  only state fields are written: ``qpos``, ``qvel``, ``ctrl``, ``mocap_*``, ``eq_active``).
* ``after_forward(data, record)``: cache what stays fixed for the episode (socket holes...).
* ``update(data, record)``: the mechanisms after physics, once per tick (latches, erasing,
  sticky stages). The only hook that changes the record or the state.
* ``evaluate(data, record) -> Evaluation``: pure; stage flags, success, failure and the
  reward terms (unweighted; the driver weighs them with :class:`~ec2c_gym.tasks.reward.Reward`).
* ``task_state(data, record)``: pure; the noiseless task-state vector. The driver adds the
  perception noise (:attr:`Task.noise_std`, drawn once per episode, advanced once per tick).
* ``episode_masses(record)``: body masses (kg) this episode needs set from the nominal model.

The single env (:class:`ec2c_gym.envs.EC2CEnv`) and the vector env
(:class:`ec2c_gym.vector.EC2CVectorEnv`) are the two drivers of these hooks.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import mujoco
import numpy as np

from ec2c_gym.config import check_number
from ec2c_gym.constants import MJCF_DIR

#: The task state stands in for a camera's estimate. Per kind of entry: the std of its
#: per-frame jitter and of its per-episode bias (a calibration error: it stays for the episode).
#:
#: * ``p`` an object's position (m): 1 mm jitter, 2 mm bias, an RGB-D estimate at half a metre;
#: * ``h`` a visible hole's centre (m): 0.5 mm jitter, no bias: the wrist camera sees the hole
#:   and the plug together from a few centimetres, so their relative position is known to about
#:   the 0.5 mm clearance per side (a larger error would make PlugClear blind too);
#: * ``q`` a quaternion component: 0.01 jitter, 0.02 bias (about 1.1 and 2.3 degrees);
#: * ``v`` a velocity (m/s, differentiated positions): 0.01 jitter, no bias;
#: * ``a`` an angle (rad): 0.01 jitter, 0.03 bias (0.6 and 1.7 degrees);
#: * ``x`` known exactly (fixtures placed by the experimenter, counts).
CAMERA_NOISE: dict[str, tuple[float, float]] = {
    "p": (0.001, 0.002),
    "h": (0.0005, 0.0),
    "q": (0.01, 0.02),
    "v": (0.01, 0.0),
    "a": (0.01, 0.03),
    "x": (0.0, 0.0),
}


@dataclass
class TaskRecord:
    """Per-episode state of a task; subclasses add fields. Plain values and arrays only."""

    def copy(self) -> TaskRecord:
        """An independent copy (arrays copied), for get_state/set_state."""
        return copy.deepcopy(self)


@dataclass(frozen=True)
class Evaluation:
    """What :meth:`Task.evaluate` says about the current state."""

    stages: dict[str, bool]
    success: bool
    #: The reward terms, unweighted, in :attr:`Task.reward_weights` order.
    terms: tuple[float, ...]
    #: The task failed irrecoverably (the episode terminates).
    failed: bool = False


def check_range(name: str, value: Any, low: float, high: float, unit: str = "") -> float:
    """``value`` as a float inside [low, high], or TypeError/ValueError naming ``name``."""
    v = check_number(name, value)
    if not low <= v <= high:
        suffix = f" {unit}" if unit else ""
        raise ValueError(f"{name} must be in [{low}, {high}]{suffix}, got {value}")
    return v


def closeness(distance: float, scale: float) -> float:
    """1 at distance 0, falling smoothly to 0: ``1 - tanh(distance / scale)`` (a reaching term)."""
    return 1.0 - math.tanh(distance / scale)


def sensor_adrs(model: Any, *names: str) -> np.ndarray:
    """The ``sensordata`` addresses of the named sensors (first value of each)."""
    return np.array([int(model.sensor(n).adr[0]) for n in names])


def free_joint_slices(model: Any, joint: str) -> tuple[slice, slice]:
    """The ``qpos`` (7) and ``qvel`` (6) slices of a free joint."""
    j = model.joint(joint)
    q, v = int(j.qposadr[0]), int(j.dofadr[0])
    return slice(q, q + 7), slice(v, v + 6)


def both_touching(sensordata: np.ndarray, adrs: np.ndarray) -> bool:
    """Whether both finger touch sensors at ``adrs`` read contact."""
    a, b = adrs.tolist()
    return sensordata[a] > 0 and sensordata[b] > 0


def around(data: Any, arm: Any, object_width: float) -> bool:
    """Whether the gripper is open at least half the object's width: with both fingers touching,
    the object is between them (closed fingers pressing on its top touch it too, no grasp)."""
    return arm.gripper_width(data) >= 0.5 * object_width


class Task:
    """Base class of the tasks; see the module docstring for the hooks."""

    #: MJCF file of the task, relative to the package's ``assets/mjcf`` folder.
    xml_file: ClassVar[str]
    #: Name prefix of each arm in the scene, in action order.
    arm_prefixes: ClassVar[tuple[str, ...]] = ("",)
    #: Length of the task-state vector.
    task_state_dim: ClassVar[int]
    #: The keys of :attr:`Evaluation.stages`, in the task's order (``evaluate`` builds its
    #: stages from them with :meth:`stages`).
    stage_names: ClassVar[tuple[str, ...]]
    #: Nominal episode length (s): the registered time limit.
    episode_s: ClassVar[float]
    #: End the episode (terminated) once the task is solved.
    terminate_on_success: ClassVar[bool] = True
    #: ``reset(options=...)`` keys this task understands, with their meaning.
    reset_options: ClassVar[dict[str, str]] = {}
    #: The reward terms and their default weights, in order (each term is documented in the
    #: env's Rewards section; :class:`~ec2c_gym.tasks.reward.Reward` weighs them).
    reward_weights: ClassVar[dict[str, float]]
    #: What each task-state entry is, one letter per entry (see :data:`CAMERA_NOISE`): the
    #: camera model's noise follows from it.
    state_kinds: ClassVar[str]

    @property
    def noise_std(self) -> np.ndarray:
        """Per-frame jitter std of each task-state entry (the camera model)."""
        return np.array([CAMERA_NOISE[k][0] for k in self.state_kinds])

    @property
    def noise_bias_std(self) -> np.ndarray:
        """Per-episode bias std of each task-state entry (the camera model)."""
        return np.array([CAMERA_NOISE[k][1] for k in self.state_kinds])

    def stages(self, *flags: bool) -> dict[str, bool]:
        """The stage flags, one per :attr:`stage_names` entry, in order."""
        return dict(zip(self.stage_names, (bool(f) for f in flags), strict=True))

    def terms(self, **values: float) -> tuple[float, ...]:
        """The reward terms as :class:`Evaluation` holds them (keys: :attr:`reward_weights`)."""
        if values.keys() != self.reward_weights.keys():
            raise KeyError(f"reward terms {sorted(values)} != {sorted(self.reward_weights)}")
        return tuple(float(values[k]) for k in self.reward_weights)

    def load_model(self) -> Any:
        """Compile the task's scene (once per env); a task may build it with ``MjSpec``."""
        return mujoco.MjModel.from_xml_path(str(MJCF_DIR / self.xml_file))

    def bind(self, model: Any, arms: list[Any]) -> None:
        """Resolve names to ids (once per model) and apply the task's fixed settings."""
        raise NotImplementedError

    def static_masses(self) -> dict[str, float]:
        """Body masses (kg, by body name) the task's keyword arguments fix for every episode."""
        return {}

    def check_options(self, options: dict[str, Any]) -> None:
        """Validate this task's reset options (unknown keys are caught by the driver)."""

    def reset(self, data: Any, rng: np.random.Generator, options: dict[str, Any]) -> TaskRecord:
        raise NotImplementedError

    def after_forward(self, data: Any, record: Any) -> None:
        """Cache what stays fixed during the episode (called after the reset's forward pass)."""

    def update(self, data: Any, record: Any) -> None:
        """Advance the task's mechanisms after physics (once per tick)."""

    def evaluate(self, data: Any, record: Any) -> Evaluation:
        raise NotImplementedError

    def task_state(self, data: Any, record: Any) -> np.ndarray:
        raise NotImplementedError

    def apply_visuals(self, model: Any, record: Any) -> None:
        """Write what the record changes in the scene's looks (called before rendering)."""

    def episode_masses(self, record: Any) -> dict[int, float]:
        """Body masses (kg, by body id) to set from the nominal model for this episode."""
        return {}

    def episode_params(self, record: Any) -> dict[str, Any]:
        """The episode's physical parameters worth recording (masses, mass class)."""
        return {}
