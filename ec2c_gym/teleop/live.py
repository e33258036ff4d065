"""A person at the controls: a device drives the commanded TCP live, in MuJoCo's viewer.

:class:`LiveOperator` is an operator (``reset``, ``(obs, info) -> action``) whose command moves
by the device's twist through :class:`~ec2c_gym.robot.commands.RelativeMapping` (``speed`` m/s
and ``turn`` rad/s at a full deflection, the gripper at 0.12 m/s), one arm at a time
(``switch_arm`` moves to the other; the one at rest holds its command); with ``wait_for_start``
it holds each episode until the device's ``start`` or first input. It remembers the session
events; :class:`EndOnRequest` ends the episode (truncated) on ``save``, ``discard``, ``reset`` or
``quit``. :class:`Viewer` is MuJoCo's passive viewer paced to real time (one 60 Hz tick per 1/60
s) with an overlay of the stage reached, C - E (mm), the TCP force, the time and the keys,
dropping frames (never more than 1/30 s apart) rather than fall behind. The session and its
recording: :mod:`ec2c_gym.datasets.record_live`; devices: :mod:`ec2c_gym.teleop.devices`; the
guide: ``docs/teleop.md``.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import numpy as np

from ec2c_gym.envs.viewer import LiveView, overlay
from ec2c_gym.operators.base import ScriptedOperator
from ec2c_gym.robot.checks import check_positive
from ec2c_gym.robot.commands import RelativeMapping
from ec2c_gym.robot.constants import GRIPPER_MAX_WIDTH_M
from ec2c_gym.teleop.devices import Device

if TYPE_CHECKING:
    from ec2c_gym.envs.base import EC2CEnv

#: The events that end an episode, in their order of precedence when several come at once.
ENDING = ("save", "discard", "reset", "quit")
#: The overlay's key help.
KEYS = "device: move C | save, discard, reset, quit | switch arm"
#: The fastest a full deflection may move the command (m/s) and turn it (rad/s).
MAX_SPEED_M_S = 0.6
MAX_TURN_RAD_S = 3.0


class LiveOperator(ScriptedOperator):
    """The device's twist applied to the command each tick (see the module docstring)."""

    def __init__(
        self, device: Device, speed: float = 0.15, turn: float = 1.0, wait_for_start: bool = False
    ) -> None:
        self.speed = check_positive("speed", speed, MAX_SPEED_M_S, "m/s")
        self.turn = check_positive("turn", turn, MAX_TURN_RAD_S, "rad/s")
        self.device = device
        self.wait_for_start = wait_for_start
        #: Called while the operator waits for the start (the viewer draws; default: a tick's
        #: sleep).
        self.idle = lambda: time.sleep(1.0 / 60.0)
        self.request: str | None = None
        self.arm = 0

    def reset(self, env: Any, obs: dict[str, Any], info: dict[str, Any]) -> None:
        u = env.unwrapped
        self.dt, self.n_arms, self.env = u.control_dt, u.n_arms, u
        self.map = RelativeMapping(
            n_arms=self.n_arms,
            max_translation_m=self.speed * self.dt,
            max_rotation_rad=self.turn * self.dt,
            gripper="delta",
            max_gripper_m=min(0.12 * self.dt, GRIPPER_MAX_WIDTH_M),
        )
        self.cmd = np.array(info["command"], dtype=np.float64)
        self.request, self.ticks = None, 0
        # The episode time as ticks over the rate: a script's 0.1 s is tick 6 exactly.
        self.rate = round(1.0 / self.dt)
        rewind = getattr(self.device, "rewind", None)
        if callable(rewind):
            rewind()

    def _take_request(self, events: frozenset[str]) -> None:
        """Keep the first of ``events`` that ends the episode (:data:`ENDING`, in that order of
        precedence) unless a request is already pending."""
        if self.request is None:
            self.request = next((e for e in ENDING if e in events), None)

    def _await_start(self) -> None:
        """Before the first tick: hold until the device sends ``start`` or any input (or a
        request: quitting while waiting)."""
        while True:
            state = self.device.read(0.0)
            moved = any(state.twist) or state.gripper != 0.0
            self._take_request(state.events)
            if moved or "start" in state.events or self.request is not None:
                return
            self.idle()

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        if self.ticks == 0 and self.wait_for_start:
            self._await_start()
        state = self.device.read(self.ticks / self.rate)
        self.ticks += 1
        if "switch_arm" in state.events:
            self.arm = (self.arm + 1) % self.n_arms
        self._take_request(state.events)
        action = np.zeros(7 * self.n_arms)
        action[7 * self.arm : 7 * self.arm + 7] = (*state.twist, state.gripper)
        self.cmd = self.map.command(action, self.cmd)
        return self.cmd.copy()

    @property
    def name(self) -> str:
        return "LiveOperator"

    def settings(self) -> dict[str, Any]:
        return {"human": True, "device": self.device.name, "speed": self.speed, "turn": self.turn}

    def episode_stats(self) -> dict[str, Any]:
        return {"ended_by": self.request or "episode end"}


class EndOnRequest(gym.Wrapper):
    """Truncates the episode once ``operator`` has a request (save, discard, reset, quit)."""

    def __init__(self, env: gym.Env, operator: LiveOperator) -> None:
        super().__init__(env)
        self.operator = operator

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated or self.operator.request is not None, info


class Viewer:
    """MuJoCo's passive viewer on an env (:class:`~ec2c_gym.envs.viewer.LiveView`), paced to
    real time, with the overlay and the keys; a closed window asks the session to quit."""

    def __init__(self, env: gym.Env, operator: LiveOperator) -> None:
        u = cast("EC2CEnv", env.unwrapped)
        self.env, self.operator = u, operator
        self.view = LiveView(u.model, u.data, u.control_dt)

    @property
    def lags(self) -> list[float]:
        """Seconds between a tick and its drawing (for the docs)."""
        return self.view.lags

    @property
    def frames(self) -> list[float]:
        """The times the frames were drawn."""
        return self.view.frames

    def __call__(self, obs: Any, info: dict[str, Any], action: Any, nobs: Any, ninfo: Any):
        if not self.view.running:
            self.operator.request = self.operator.request or "quit"
            return
        self.view.draw(*self._texts(ninfo))

    def idle(self) -> None:
        """Draw the scene while the session waits for the start (one tick's time)."""
        if not self.view.running:
            self.operator.request = self.operator.request or "quit"
            return
        self.view.hold(["waiting"], ["start (space) or move the device"])

    def _texts(self, info: dict[str, Any]) -> tuple[list[str], list[str]]:
        """The env's overlay for the arm the device drives, the arm and the keys."""
        a = self.operator.arm
        labels, values = overlay(self.env.data.time, info, self.env.n_arms)
        if self.env.n_arms > 1:  # the driven arm's lines only
            keep = [0, 1, 2 + 2 * a, 3 + 2 * a]
            labels, values = [labels[i] for i in keep], [values[i] for i in keep]
            labels = [label.replace(f" ({a})", "") for label in labels]
        labels = [*labels[:2], "arm", *labels[2:], "keys"]
        return labels, [*values[:2], f"{a}", *values[2:], KEYS]

    def close(self) -> None:
        self.view.close()


def script_from_commands(
    commands: np.ndarray, first: np.ndarray, operator: LiveOperator, dt: float
) -> list[dict[str, Any]]:
    """A device script (:class:`~ec2c_gym.teleop.devices.ScriptedDevice` lines) whose twists
    reproduce ``commands`` (one per tick, from ``first``) through ``operator``'s mapping (reset
    on the episode), then hold: a recorded command stream replayed through a device. A move
    faster than the mapping allows is spread over the next ticks."""
    lines, last = [], np.asarray(first, dtype=np.float64)
    for i, cmd in enumerate(np.asarray(commands, dtype=np.float64)):
        a = operator.map.action_for(cmd, last)[:7].astype(np.float64)
        lines.append({"t": i * dt, "twist": a[:6].tolist(), "gripper": float(a[6])})
        last = operator.map.command(np.concatenate([a, np.zeros(len(cmd) - 7)]), last)
    lines.append({"t": len(lines) * dt})
    return lines


__all__ = ["EndOnRequest", "LiveOperator", "Viewer", "script_from_commands"]
