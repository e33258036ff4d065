"""Configuration as data: frozen dataclasses validated once, seconds converted to steps once."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ec2c_gym.constants import CTRL_HISTORY_SAMPLES

#: Physics timestep of every scene (s): 480 Hz, 8 substeps per 60 Hz control tick.
PHYSICS_DT_S = 1.0 / 480.0
#: Control period (s): the paper's 60 Hz.
CONTROL_DT_S = 1.0 / 60.0
#: Longest command delay the actuators' history buffer can hold (s).
MAX_COMMAND_DELAY_S = (CTRL_HISTORY_SAMPLES - 1) * PHYSICS_DT_S

OBS_MODES = ("E", "C", "EC")


def check_number(name: str, value: float) -> float:
    """``value`` as a float, or TypeError (not a number) / ValueError (NaN, inf) naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return float(value)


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

    @property
    def command_delay_steps(self) -> int:
        """The delay in physics steps, the unit MuJoCo's history buffer resolves."""
        return round(self.command_delay / PHYSICS_DT_S)


@dataclass(frozen=True)
class ObservationConfig:
    """What the policy sees.

    Attributes:
        obs_mode: ``"E"`` (execution only), ``"C"`` (command only) or ``"EC"`` (both, the
            paper's EC2C input).
        obs_history: T_obs, the number of control ticks in each proprioceptive window.
        cameras: Camera names to render into ``obs["images"]`` (``"wrist"``, ``"head"``).
        image_size: (height, width) of camera observations, pixels.
        task_state: Include the task-state vector (noisy object poses standing in for
            perception) as ``obs["task_state"]``.
    """

    obs_mode: str = "EC"
    obs_history: int = 1
    cameras: tuple[str, ...] = ()
    image_size: tuple[int, int] = (96, 96)
    task_state: bool = True

    def __post_init__(self) -> None:
        if self.obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {self.obs_mode!r}")
        if isinstance(self.obs_history, bool) or not isinstance(self.obs_history, int):
            raise TypeError(f"obs_history must be an int, got {type(self.obs_history).__name__}")
        if not 1 <= self.obs_history <= 600:
            raise ValueError(f"obs_history must be in [1, 600], got {self.obs_history}")
        if not isinstance(self.cameras, tuple) or not all(isinstance(c, str) for c in self.cameras):
            raise TypeError("cameras must be a tuple of camera names")
        if len(set(self.cameras)) != len(self.cameras):
            raise ValueError(f"cameras has duplicates: {self.cameras}")
        h, w = self.image_size
        if not (isinstance(h, int) and isinstance(w, int) and 8 <= h <= 2048 and 8 <= w <= 2048):
            raise ValueError(f"image_size must be two ints in [8, 2048], got {self.image_size}")
