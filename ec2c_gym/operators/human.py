"""A human-like teleoperation model layered over any task's scripted operator.

:class:`HumanOperator` wraps a privileged scripted operator (:func:`make_operator`;
:func:`make_human_operator` does both) and is itself a :class:`ScriptedOperator`: ``reset(env,
obs, info, seed=None)``, then one command per call. It adds a perception delay (its output is
the inner operator's plan of k ticks before, slowed in the inner operator's
:attr:`~ScriptedOperator.fine_phases`), a per-episode speed factor, a critically damped low-pass
(angles on their wrapped difference, the gripper delayed instead, a ``ballistic`` motion
unsmoothed), a smooth path offset while in free-space transit and, with ``perturb_prob``, one
recovery perturbation in a :attr:`~ScriptedOperator.transit_phases` phase. Its parameters are a
frozen, validated :class:`HumanModelConfig` (``TypeError`` / ``ValueError`` out of range); every
per-episode value (:class:`HumanEpisodeParams`) is drawn from ``default_rng([seed, 0xEC2C])`` of
the episode seed, never from the env's stream. :meth:`HumanOperator.episode_params` returns the
configuration, the draws and the perturbation's tick. How each part works: ``docs/operators.md``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.views import task_view
from ec2c_gym.operators.base import ScriptedOperator
from ec2c_gym.operators.lookup import make_operator
from ec2c_gym.robot.checks import check_plain_number, check_plain_pair
from ec2c_gym.robot.config import CONTROL_DT_S
from ec2c_gym.tasks.view import TaskView

#: Reaction time (s) of the servo to a command step (90 % of a free-space step, README): the
#: loop delay a scripted operator's fine corrections were tuned for.
SERVO_RESPONSE_S = 0.117

#: Pose components of one arm's command that are angles (wrapped when filtered).
_ANGLES = np.array([False, False, False, True, True, True, False])


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass(frozen=True)
class HumanModelConfig:
    """Parameters of the human-like operator model (per-episode values are drawn from ranges).

    Attributes:
        delay_range_s: Perception delay (s), uniform per episode, rounded to whole control ticks
            (1/60 s). Range within [0, 0.5].
        speed_factor_range: Multiplier of the scripted operator's free-space speed, uniform per
            episode. Range within [0.2, 2].
        smoothing_range_s: Time constant (s) of each of the two cascaded first-order filters of
            the motor smoothing, uniform per episode (0 disables smoothing). Range within
            [0, 0.3].
        path_noise_m: Standard deviation (m) of the smooth random path offset per axis
            (0 disables it). Range [0, 0.03].
        path_noise_time_s: Correlation time (s) of the path offset. Range (0, 10].
        path_gate_speed: Planned TCP speeds (m/s, min and max) between which the path offset is
            applied. Range within [0, 5].
        gate_time_s: Time constant (s) with which the path-offset gate opens and closes. Range
            (0, 5].
        perturb_prob: Probability per episode of one supervisor perturbation. Range [0, 1].
        perturb_after_range_s: Earliest time (s) of the perturbation, uniform per episode; it
            happens at the first transit tick from then on. Range within [0, 60].
        perturb_magnitude_range_m: Horizontal displacement (m), uniform per episode. Range
            within [0, 0.1].
        perturb_push_s: Duration (s) of the supervisor's push (minimum jerk). Range (0, 2].
        perturb_recover_range_s: Duration (s) of the operator's recovery (minimum jerk),
            uniform per episode. Range within (0, 5].
        lift_scale_range: Multiplier of the height the operator lifts an object to, uniform
            per episode: a person does not lift to the same millimetre twice (0.8-1.2: 72-108
            mm for the conveyor's 90 mm). Range within [0.5, 1.5].
        lift_time_scale_range: Multiplier of the lift's duration, uniform per episode (0.75-1.25:
            0.6-1.0 s for the conveyor's 0.8 s). Range within [0.5, 2].
        wrist_tilt_max_rad: Largest wrist roll and pitch (rad) the operator holds while lifting
            and carrying, each uniform in [-max, max] per episode (0.05 rad, 2.9 degrees: a hand
            on a leader arm is not level to a degree). Range [0, 0.2].

    The last three reach the scripted operator through
    :meth:`~ec2c_gym.operators.base.ScriptedOperator.apply_variation`; operators without a lift
    ignore them.
    """

    delay_range_s: tuple[float, float] = (0.10, 0.20)
    speed_factor_range: tuple[float, float] = (0.75, 1.15)
    smoothing_range_s: tuple[float, float] = (0.02, 0.05)
    path_noise_m: float = 0.004
    path_noise_time_s: float = 0.6
    path_gate_speed: tuple[float, float] = (0.06, 0.6)
    gate_time_s: float = 0.25
    perturb_prob: float = 0.3
    perturb_after_range_s: tuple[float, float] = (0.3, 4.0)
    perturb_magnitude_range_m: tuple[float, float] = (0.02, 0.04)
    perturb_push_s: float = 0.15
    perturb_recover_range_s: tuple[float, float] = (0.5, 0.9)
    lift_scale_range: tuple[float, float] = (0.8, 1.2)
    lift_time_scale_range: tuple[float, float] = (0.75, 1.25)
    wrist_tilt_max_rad: float = 0.05

    def __post_init__(self) -> None:
        check_plain_pair("delay_range_s", self.delay_range_s, 0.0, 0.5)
        check_plain_pair("speed_factor_range", self.speed_factor_range, 0.2, 2.0)
        check_plain_pair("smoothing_range_s", self.smoothing_range_s, 0.0, 0.3)
        check_plain_number("path_noise_m", self.path_noise_m, 0.0, 0.03)
        check_plain_number("path_noise_time_s", self.path_noise_time_s, 1e-3, 10.0)
        check_plain_pair("path_gate_speed", self.path_gate_speed, 0.0, 5.0)
        check_plain_number("gate_time_s", self.gate_time_s, 1e-3, 5.0)
        check_plain_number("perturb_prob", self.perturb_prob, 0.0, 1.0)
        check_plain_pair("perturb_after_range_s", self.perturb_after_range_s, 0.0, 60.0)
        check_plain_pair("perturb_magnitude_range_m", self.perturb_magnitude_range_m, 0.0, 0.1)
        check_plain_number("perturb_push_s", self.perturb_push_s, 1e-3, 2.0)
        check_plain_pair("perturb_recover_range_s", self.perturb_recover_range_s, 1e-3, 5.0)
        check_plain_pair("lift_scale_range", self.lift_scale_range, 0.5, 1.5)
        check_plain_pair("lift_time_scale_range", self.lift_time_scale_range, 0.5, 2.0)
        check_plain_number("wrist_tilt_max_rad", self.wrist_tilt_max_rad, 0.0, 0.2)
        # Tuples, not lists, so that the frozen config is hashable and records as JSON arrays.
        for name in (
            "delay_range_s",
            "speed_factor_range",
            "smoothing_range_s",
            "path_gate_speed",
            "perturb_after_range_s",
            "perturb_magnitude_range_m",
            "perturb_recover_range_s",
            "lift_scale_range",
            "lift_time_scale_range",
        ):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))


#: :class:`HumanModelConfig` fields that switch the per-episode lift and wrist variation off (the
#: first operator model: the same lift and a level wrist every episode).
NO_VARIATION: dict[str, Any] = {
    "lift_scale_range": (1.0, 1.0),
    "lift_time_scale_range": (1.0, 1.0),
    "wrist_tilt_max_rad": 0.0,
}


@dataclass(frozen=True)
class OperatorVariation:
    """How a person's execution of the script varies in one episode.

    Attributes:
        lift_scale: Multiplier of the lift height.
        lift_time_scale: Multiplier of the lift duration.
        wrist_tilt_rad: Wrist (roll, pitch) held while lifting and carrying (rad).
    """

    lift_scale: float = 1.0
    lift_time_scale: float = 1.0
    wrist_tilt_rad: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class HumanEpisodeParams:
    """The values drawn for one episode (see :class:`HumanModelConfig` for the meaning).

    Attributes:
        seed: The episode seed they were drawn from (None: the model's own stream).
        delay_ticks: Perception delay in control ticks; ``delay_s`` = ticks / 60.
        delay_s: The delay actually applied (s).
        speed_factor: Free-space speed multiplier.
        smoothing_s: Filter time constant (s).
        perturb: Whether a perturbation is planned this episode.
        perturb_after_s: Earliest time of the perturbation (s).
        perturb_direction: Unit horizontal direction (x, y) of the displacement.
        perturb_magnitude_m: Displacement (m).
        recover_s: Duration of the recovery (s).
        variation: What the scripted operator varies (:class:`OperatorVariation`).
    """

    seed: int | None
    delay_ticks: int
    delay_s: float
    speed_factor: float
    smoothing_s: float
    perturb: bool
    perturb_after_s: float
    perturb_direction: tuple[float, float]
    perturb_magnitude_m: float
    recover_s: float
    variation: OperatorVariation


class HumanOperator(ScriptedOperator):
    """Human-like teleoperation over a scripted ``inner`` operator (see the module docstring).

    Args:
        inner: The task's scripted operator (``make_operator(env_id)``).
        config: The model's parameters.
    """

    def __init__(self, inner: ScriptedOperator, config: HumanModelConfig | None = None) -> None:
        if isinstance(inner, HumanOperator):
            raise TypeError("inner is already a HumanOperator")
        self.inner = inner
        self.config = config if config is not None else HumanModelConfig()
        self._base_speed = getattr(inner, "speed", None)
        self._base_lead = getattr(inner, "lead_time", None)
        self._transit = inner.transit_phases
        self._fine = inner.fine_phases
        self._fallback_rng = np.random.default_rng(0xEC2C)
        self.params: HumanEpisodeParams | None = None

    # ------------------------------------------------------------------ per episode
    def _draw(self, seed: int | None) -> HumanEpisodeParams:
        c = self.config
        rng = np.random.default_rng([seed, 0xEC2C]) if seed is not None else self._fallback_rng
        u = rng.uniform
        delay_ticks = round(u(*c.delay_range_s) / CONTROL_DT_S)
        angle = u(-math.pi, math.pi)
        params = HumanEpisodeParams(
            seed=seed,
            delay_ticks=delay_ticks,
            delay_s=delay_ticks * CONTROL_DT_S,
            speed_factor=float(u(*c.speed_factor_range)),
            smoothing_s=float(u(*c.smoothing_range_s)),
            perturb=bool(u() < c.perturb_prob),
            perturb_after_s=float(u(*c.perturb_after_range_s)),
            perturb_direction=(math.cos(angle), math.sin(angle)),
            perturb_magnitude_m=float(u(*c.perturb_magnitude_range_m)),
            recover_s=float(u(*c.perturb_recover_range_s)),
            # Drawn after every earlier value, so those stay what they were without it.
            variation=OperatorVariation(
                lift_scale=float(u(*c.lift_scale_range)),
                lift_time_scale=float(u(*c.lift_time_scale_range)),
                wrist_tilt_rad=(
                    float(u(-c.wrist_tilt_max_rad, c.wrist_tilt_max_rad)),
                    float(u(-c.wrist_tilt_max_rad, c.wrist_tilt_max_rad)),
                ),
            ),
        )
        # The path-offset noise comes from a child stream, so its length never shifts the draws.
        self._noise_rng = np.random.default_rng(rng.integers(0, 2**63))
        return params

    def reset(
        self,
        env: gym.Env | TaskView,
        obs: dict[str, Any],
        info: dict[str, Any],
        seed: int | None = None,
    ) -> None:
        view = task_view(env)
        if seed is None:
            seed = view.np_random_seed
            if seed is not None and seed < 0:  # gymnasium: -1 when not seeded by an int
                seed = None
        p = self._draw(None if seed is None else int(seed))
        self.params = p
        if self._base_speed is not None:
            self.inner.speed = self._base_speed * p.speed_factor  # type: ignore[attr-defined]
        if self._base_lead is not None:
            # A practised operator leads a moving target by their own latency.
            self.inner.lead_time = (  # type: ignore[attr-defined]
                self._base_lead + p.delay_s + 2.0 * p.smoothing_s
            )
        self.inner.apply_variation(p.variation)
        self.inner.reset(view, obs, info)
        self.dt = view.control_dt
        cmd0 = np.asarray(info["command"], dtype=np.float64).copy()
        self.n_arms = len(cmd0) // 7
        self._angles = np.tile(_ANGLES, self.n_arms)
        self._delay: deque[np.ndarray] = deque([cmd0.copy() for _ in range(p.delay_ticks)])
        self._ballistic_delay: deque[bool] = deque([False] * p.delay_ticks)
        self._plan = cmd0.copy()
        self._y1, self._y2 = cmd0.copy(), cmd0.copy()
        self._prev_delayed = cmd0.copy()
        self._noise: np.ndarray = np.zeros((self.n_arms, 3))
        self._gate = np.zeros(self.n_arms)
        self.tick = 0
        self.perturbed_tick: int | None = None
        self.perturbed_arm: int | None = None
        self._perturb_end: int | None = None
        self._grip_delay: deque[np.ndarray] = deque(
            [cmd0[6::7].copy() for _ in range(round(2.0 * p.smoothing_s / self.dt))]
        )
        self._in_fine = False
        self._settle_until = -1
        # Fine corrections slowed so that gain x loop delay stays what the operator was tuned for.
        self._beta = SERVO_RESPONSE_S / (SERVO_RESPONSE_S + p.delay_s + 2.0 * p.smoothing_s)
        self._settle_ticks = p.delay_ticks + round(
            (4.0 * p.smoothing_s + SERVO_RESPONSE_S) / self.dt
        )
        self._push_ticks = max(1, round(self.config.perturb_push_s / self.dt))
        self._recover_ticks = max(1, round(p.recover_s / self.dt))

    def episode_stats(self) -> dict[str, Any]:
        return self.inner.episode_stats()

    def shared(self) -> dict[int, Any]:
        """The inner operator's: a copy (the inner operator's state, the human model's random
        state and delays) shares the view of the env and its task."""
        return self.inner.shared()

    def set_command(self, command: np.ndarray) -> None:
        """Replace the inner operator's command."""
        self.inner.set_command(command)

    def tell_pause(self, ticks: int | None, period: int | None = None) -> None:
        """The inner operator's plan reaches the command ``delay_ticks`` later, so it is told
        the ticks before the hold that its plan will meet: ``ticks`` less the delay, on the
        holds' period (before ``reset`` there is no delay yet: forwarded as told)."""
        super().tell_pause(ticks, period)  # validated, and kept as told
        ticks, period = self.ticks_to_pause, self.pause_period
        if self.params is not None and ticks is not None and period is not None:
            ticks = (ticks - self.params.delay_ticks - 1) % period + 1
        self.inner.tell_pause(ticks, period)

    @property
    def name(self) -> str:
        return self.inner.name

    def settings(self) -> dict[str, Any]:
        return self.inner.settings()

    def episode_params(self) -> dict[str, Any]:
        """Configuration, sampled values and events of the current episode (JSON-ready)."""
        if self.params is None:
            raise RuntimeError("reset() the operator first")
        return {
            "model": "HumanOperator",
            "inner": type(self.inner).__name__,
            "config": asdict(self.config),
            "episode": asdict(self.params),
            "perturbed_tick": self.perturbed_tick,
            "perturbed_arm": self.perturbed_arm,
        }

    # ------------------------------------------------------------------ helpers
    def _transit_arm(self) -> int | None:
        for attr, phases, arm in self._transit:
            if getattr(self.inner, attr, None) in phases:
                return arm
        return None

    def _is_fine(self) -> bool:
        return any(getattr(self.inner, attr, None) in phases for attr, phases in self._fine)

    def _displacement(self) -> np.ndarray:
        """The supervisor's displacement (n_arms, 3) at the current tick."""
        d = np.zeros((self.n_arms, 3))
        if self.perturbed_tick is None or self.perturbed_arm is None:
            return d
        p = self.params
        assert p is not None
        t = self.tick - self.perturbed_tick
        push, react = self._push_ticks, p.delay_ticks
        if t < push:
            s = _min_jerk((t + 1) / push)
        elif t < push + react:
            s = 1.0
        else:
            s = 1.0 - _min_jerk((t - push - react + 1) / self._recover_ticks)
        d[self.perturbed_arm, :2] = s * p.perturb_magnitude_m * np.asarray(p.perturb_direction)
        return d

    # ------------------------------------------------------------------ policy
    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        p = self.params
        if p is None:
            raise RuntimeError("reset() the operator first")
        t = self.tick
        # 1. Plan (the inner operator on current state; paused during an intervention).
        paused = self._perturb_end is not None and t < self._perturb_end
        if (
            not paused
            and p.perturb
            and self.perturbed_tick is None
            and t * self.dt >= p.perturb_after_s
        ):
            arm = self._transit_arm()
            if arm is not None:
                self.perturbed_tick, self.perturbed_arm = t, arm
                self._perturb_end = t + self._push_ticks + p.delay_ticks + self._recover_ticks
                paused = True
        paused = paused or t < self._settle_until
        if not paused:
            plan = np.asarray(self.inner(obs, info), dtype=np.float64).copy()
            fine = self._is_fine()
            if fine and self._in_fine:
                plan = self._plan + self._beta * (plan - self._plan)
                inner_cmd = getattr(self.inner, "cmd", None)
                if isinstance(inner_cmd, np.ndarray) and inner_cmd.shape == plan.shape:
                    inner_cmd[:] = plan
            elif fine:
                # Entering a fine phase: wait until the hand has caught up with the plan.
                self._settle_until = t + 1 + self._settle_ticks
            self._in_fine = fine
            self._plan = plan
        # 2. Perception delay: the plan made k ticks ago.
        self._delay.append(self._plan.copy())
        delayed = self._delay.popleft()
        self._ballistic_delay.append(bool(self.inner.ballistic))
        ballistic = self._ballistic_delay.popleft()
        # 3. Path variation, gated by the planned speed, and the supervisor's displacement.
        cmd = delayed.copy()
        c = self.config
        speed = np.linalg.norm(
            (delayed - self._prev_delayed).reshape(self.n_arms, 7)[:, :3], axis=1
        )
        self._prev_delayed = delayed
        speed /= self.dt
        lo, hi = c.path_gate_speed
        target = ((speed >= lo) & (speed <= hi)).astype(float)
        self._gate += (target - self._gate) * (1.0 - math.exp(-self.dt / c.gate_time_s))
        if c.path_noise_m > 0.0:
            a = math.exp(-self.dt / c.path_noise_time_s)
            self._noise = a * self._noise + c.path_noise_m * math.sqrt(
                1.0 - a * a
            ) * self._noise_rng.standard_normal(self._noise.shape)
        offset = self._gate[:, None] * self._noise + self._displacement()
        cmd.reshape(self.n_arms, 7)[:, :3] += offset
        # 4. Motor smoothing: critically damped second order (two exact first-order stages).
        if ballistic:
            out = cmd
            self._y1[:], self._y2[:] = cmd, cmd
            for grip in self._grip_delay:
                grip[:] = cmd[6::7]
        elif p.smoothing_s > 0.0:
            alpha = 1.0 - math.exp(-self.dt / p.smoothing_s)
            for stage, src in ((1, cmd), (2, None)):
                y = self._y1 if stage == 1 else self._y2
                x = src if src is not None else self._y1
                diff = x - y
                diff[self._angles] = (diff[self._angles] + math.pi) % (2 * math.pi) - math.pi
                y += alpha * diff
            out = self._y2.copy()
            out[self._angles] = (out[self._angles] + math.pi) % (2 * math.pi) - math.pi
            # The gripper is not low-passed (opening and closing are discrete acts) but delayed
            # by the filter's ramp lag, so that it stays in step with the filtered position.
            self._grip_delay.append(cmd[6::7].copy())
            out[6::7] = self._grip_delay.popleft()
        else:
            out = cmd
        self.tick += 1
        return out


def make_human_operator(env_id: str, config: HumanModelConfig | None = None) -> HumanOperator:
    """The human-like model over ``env_id``'s scripted operator."""
    return HumanOperator(make_operator(env_id), config)
