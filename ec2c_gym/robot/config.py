"""Configuration as data: frozen dataclasses validated once, seconds converted to steps once."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ec2c_gym.robot.checks import check_image_size, check_int, check_number
from ec2c_gym.robot.constants import CTRL_HISTORY_SAMPLES, ENCODER_NOISE_RAD, ENCODER_RESOLUTION_RAD

#: Physics timestep of every scene (s): 480 Hz, 8 substeps per 60 Hz control tick.
PHYSICS_DT_S = 1.0 / 480.0
#: Control period (s): the paper's 60 Hz.
CONTROL_DT_S = 1.0 / 60.0
#: Longest command delay the actuators' history buffer can hold (s).
MAX_COMMAND_DELAY_S = (CTRL_HISTORY_SAMPLES - 1) * PHYSICS_DT_S

OBS_MODES = ("E", "C", "EC")
#: The type of an observation mode (one of :data:`OBS_MODES`).
ObsMode = Literal["E", "C", "EC"]


@dataclass(frozen=True)
class ControllerConfig:
    """The follower's servo stack: what opens the gap between command and execution.

    Attributes:
        gain_scale: Multiplies every arm joint's position gain kp and damping gain kv
            (1.0 = the calibrated ARX-R5 gains of ``arx_r5.xml``). Range (0, 10].
        gravcomp_scale: Fraction of each link's weight that the servo's gravity compensation
            cancels (through the actuators, so within their torque limits). Below 1 the arm
            sags under gravity. Range [0, 1].
        command_delay: Transport latency of the command from the leader to the follower's
            servo, in seconds, realised with MuJoCo's actuator ``delay`` (resolution one physics
            step, 1/480 s). Range [0, MAX_COMMAND_DELAY_S].
        payload_mass: Mass (kg) attached to the wrist that gravity compensation does not know
            (the paper's payload shift used 0.5). Range [0, 2].
    """

    gain_scale: float = 1.0
    gravcomp_scale: float = 0.9
    command_delay: float = 0.03
    payload_mass: float = 0.0

    def __post_init__(self) -> None:
        gain = check_number("gain_scale", self.gain_scale)
        if not 0.0 < gain <= 10.0:
            raise ValueError(f"gain_scale must be in (0, 10], got {gain}")
        grav = check_number("gravcomp_scale", self.gravcomp_scale)
        if not 0.0 <= grav <= 1.0:
            raise ValueError(f"gravcomp_scale must be in [0, 1], got {grav}")
        delay = check_number("command_delay", self.command_delay)
        if not 0.0 <= delay <= MAX_COMMAND_DELAY_S:
            raise ValueError(
                f"command_delay must be in [0, {MAX_COMMAND_DELAY_S:.3f}] s, got {delay}"
            )
        payload = check_number("payload_mass", self.payload_mass)
        if not 0.0 <= payload <= 2.0:
            raise ValueError(f"payload_mass must be in [0, 2] kg, got {payload}")
        for name, value in (
            ("gain_scale", gain),
            ("gravcomp_scale", grav),
            ("command_delay", delay),
            ("payload_mass", payload),
        ):
            object.__setattr__(self, name, value)  # numpy scalars stored as floats

    @property
    def command_delay_steps(self) -> int:
        """The delay in physics steps, the unit MuJoCo's history buffer resolves."""
        return round(self.command_delay / PHYSICS_DT_S)


#: How the task state is perceived (:attr:`ObservationConfig.perception`).
PERCEPTION_MODES = ("camera", "exact")
#: The prefix of a camera's feature in a dataset and a policy batch (LeRobot's convention).
IMAGES_PREFIX = "observation.images."


def camera_feature(camera: str) -> str:
    """A camera's feature key: ``observation.images.<camera>``, with a prefixed arm's ``/``
    written ``.`` (LeRobot refuses ``/`` in feature names: ``left/wrist`` ->
    ``observation.images.left.wrist``)."""
    return IMAGES_PREFIX + camera.replace("/", ".")


def camera_of_feature(key: str) -> str:
    """The camera whose feature key is ``key`` (the inverse of :func:`camera_feature`)."""
    return key.removeprefix(IMAGES_PREFIX).replace(".", "/")


#: The scene's looks (``ec2c_gym.envs.visual``): A1 as modelled, A2 another room.
VISUAL_CONDITIONS = ("A1", "A2")


@dataclass(frozen=True)
class ObservationConfig:
    """What the policy sees.

    Attributes:
        obs_mode: ``"E"`` (execution only), ``"C"`` (command only) or ``"EC"`` (both, the
            paper's EC2C input).
        obs_history: T_obs, the number of rows in each proprioceptive window.
        history_stride: Control ticks between the window's rows: the window covers ticks
            t - (T_obs - 1) * stride .. t. The paper's dynamic tasks: ``obs_history=9,
            history_stride=3`` (9 model steps at 20 Hz, 0.45 s). Range [1, 60].
        cameras: Camera names to render into ``obs["images"]`` (``"wrist"``, ``"head"``); a
            tuple or list (a bare string is rejected: it is not a list of names).
        image_size: (height, width) of camera observations, pixels, each in [8, 2048].
        camera_every: Render the cameras every this many control ticks and repeat the last
            frame in between (the paper's cameras run at 20 Hz: 3). Range [1, 60].
        visual_condition: What the cameras show: ``"A1"`` (the scene as modelled) or ``"A2"``
            (other lighting and tabletop, the cameras remounted each episode; see
            ``ec2c_gym.envs.visual``). The physics and the task state are the same under both.
        task_state: Include the task-state vector (noisy object poses standing in for
            perception) as ``obs["task_state"]``.
        perception: The task state's errors: ``"camera"`` (the camera model of
            ``ec2c_gym.tasks.perception``: each camera's per-episode calibration error, which
            moves everything it sees together, and per-frame jitter) or ``"exact"`` (the true
            values).
        encoder_resolution: Quantisation step of the arm joints' measured angles (rad; 0: none).
        encoder_noise: Std of the white noise on the measured arm joint angles (rad; 0: none).
            Both default to the assumed real encoder (``ec2c_gym.robot.constants``); range [0, 0.1].
    """

    obs_mode: str = "EC"
    obs_history: int = 1
    history_stride: int = 1
    cameras: tuple[str, ...] = ()
    image_size: tuple[int, int] = (96, 96)
    camera_every: int = 1
    visual_condition: str = "A1"
    task_state: bool = True
    perception: str = "camera"
    encoder_resolution: float = ENCODER_RESOLUTION_RAD
    encoder_noise: float = ENCODER_NOISE_RAD

    def __post_init__(self) -> None:
        if self.obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {self.obs_mode!r}")
        check_int("obs_history", self.obs_history, 1, 600)
        check_int("history_stride", self.history_stride, 1, 60)
        check_int("camera_every", self.camera_every, 1, 60)
        cams = self.cameras
        if isinstance(cams, (str, bytes)) or not isinstance(cams, (tuple, list)):
            raise TypeError(f"cameras must be a tuple of camera names, got {cams!r}")
        if not all(isinstance(c, str) for c in cams):
            raise TypeError(f"cameras must be a tuple of camera names, got {cams!r}")
        if len(set(cams)) != len(cams):
            raise ValueError(f"cameras has duplicates: {cams}")
        object.__setattr__(self, "cameras", tuple(cams))
        object.__setattr__(self, "image_size", check_image_size("image_size", self.image_size))
        if not isinstance(self.task_state, (bool, np.bool_)):
            raise TypeError(f"task_state must be a bool, got {self.task_state!r}")
        object.__setattr__(self, "obs_history", int(self.obs_history))
        object.__setattr__(self, "history_stride", int(self.history_stride))
        object.__setattr__(self, "camera_every", int(self.camera_every))
        object.__setattr__(self, "task_state", bool(self.task_state))
        if self.visual_condition not in VISUAL_CONDITIONS:
            raise ValueError(
                f"visual_condition must be one of {VISUAL_CONDITIONS}, "
                f"got {self.visual_condition!r}"
            )
        if self.perception not in PERCEPTION_MODES:
            raise ValueError(
                f"perception must be one of {PERCEPTION_MODES}, got {self.perception!r}"
            )
        for name in ("encoder_resolution", "encoder_noise"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise TypeError(f"{name} must be a number of radians, got {value!r}")
            if not (math.isfinite(value) and 0.0 <= value <= 0.1):
                raise ValueError(f"{name} must be in [0, 0.1] rad, got {value!r}")
            object.__setattr__(self, name, float(value))
