"""Input devices for a person at the controls: what the device asks of the commanded TCP this tick.

A device's ``read(t)`` (``t`` the episode time, s) returns a :class:`DeviceState`: a twist
(``[vx, vy, vz, wx, wy, wz]``, each in [-1, 1], a fraction of the session's top linear and
angular speeds, in the arm's base frame), a gripper request (-1 close, 0 hold, +1 open) and the
session events since the last read (:data:`EVENTS`). :class:`ScriptedDevice` replays a file of
timed states (JSON lines ``{"t": s, "twist": [...], "gripper": g, "events": [...]}``, each held
until the next) and drives the tests and headless runs; :class:`KeyboardDevice` reads LeRobot's
end-effector key layout through ``pynput``; :class:`LeRobotDevice` adapts LeRobot's end-effector
teleoperators (its gamepad, through ``pygame`` or ``hidapi``); :class:`SpaceMouseDevice` reads
a 3Dconnexion SpaceMouse through ``pyspacemouse``. :func:`make_device` builds one by name.
Packages and permissions: ``docs/teleop.md``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

#: The session events a device can send: begin the episode (where the session waits for it),
#: keep it, drop it, start it over, stop the session, and (bimanual tasks) drive the other arm.
EVENTS = ("start", "save", "discard", "reset", "quit", "switch_arm")
#: The device names :func:`make_device` knows (``script:PATH`` replays a file).
DEVICES = ("keyboard", "gamepad", "spacemouse", "script:PATH")


@dataclass(frozen=True)
class DeviceState:
    """One reading: the twist and gripper a person asks for, and the events they sent."""

    twist: tuple[float, ...] = (0.0,) * 6
    gripper: float = 0.0
    events: frozenset[str] = field(default_factory=frozenset)


class Device(Protocol):
    """What the live session reads each tick."""

    name: str

    def read(self, t: float) -> DeviceState: ...

    def close(self) -> None: ...


def _state(raw: Any, where: str) -> tuple[float, DeviceState]:
    """A file line's time and state, or ValueError naming the line and the problem."""
    if not isinstance(raw, dict) or "t" not in raw:
        raise ValueError(f"{where}: each line must be an object with a time 't'")
    twist = tuple(float(v) for v in raw.get("twist", (0.0,) * 6))
    gripper = float(raw.get("gripper", 0.0))
    events = frozenset(raw.get("events", ()))
    t = float(raw["t"])
    if len(twist) != 6 or not all(math.isfinite(v) and abs(v) <= 1.0 for v in (*twist, gripper)):
        raise ValueError(f"{where}: twist must be 6 numbers and gripper one, each in [-1, 1]")
    if not events <= set(EVENTS) or not math.isfinite(t) or t < 0:
        raise ValueError(f"{where}: events must be among {EVENTS} and t a time >= 0")
    return t, DeviceState(twist, gripper, events)


class ScriptedDevice:
    """Timed states from a JSON-lines file (or a list of dicts): each holds until the next;
    an event is sent once, at the first read at or after its time."""

    def __init__(self, script: str | Path | list[dict[str, Any]], name: str = "script") -> None:
        if isinstance(script, (str, Path)):
            try:
                lines = [ln for ln in Path(script).read_text().splitlines() if ln.strip()]
                raw = [json.loads(ln) for ln in lines]
            except (OSError, json.JSONDecodeError) as exc:
                raise ValueError(f"cannot read the device script {script}: {exc}") from None
        else:
            raw = list(script)
        steps = [_state(r, f"device script line {i + 1}") for i, r in enumerate(raw)]
        if not steps or [t for t, _ in steps] != sorted(t for t, _ in steps):
            raise ValueError("a device script needs at least one line, in time order")
        self.name = name
        self._times = np.array([t for t, _ in steps])
        self._states = [s for _, s in steps]
        self._sent = -1

    def rewind(self) -> None:
        """Start the script over (the next episode replays it)."""
        self._sent = -1

    def read(self, t: float) -> DeviceState:
        i = int(np.searchsorted(self._times, t, side="right")) - 1
        if i < 0:
            return DeviceState()
        events = frozenset().union(*(s.events for s in self._states[self._sent + 1 : i + 1]))
        self._sent = max(self._sent, i)
        current = self._states[i]
        return DeviceState(current.twist, current.gripper, events)

    def close(self) -> None:
        pass


#: LeRobot's episode events and the session's.
_LEROBOT_EVENTS = {"success": "save", "rerecord_episode": "discard", "terminate_episode": "quit"}


class LeRobotDevice:
    """A LeRobot end-effector teleoperator (``get_action``: ``delta_x/y/z`` in [-1, 1] and
    ``gripper`` 0 close, 1 stay, 2 open; ``get_teleop_events``) as a device: translation only."""

    def __init__(self, teleop: Any, name: str) -> None:
        self.teleop, self.name = teleop, name
        teleop.connect()

    def read(self, t: float) -> DeviceState:
        action = self.teleop.get_action()
        raw = self.teleop.get_teleop_events()
        events = set()
        for key, value in raw.items():
            event = _LEROBOT_EVENTS.get(getattr(key, "value", key))
            if value and event is not None:
                events.add(event)
        if "save" in events:
            events.discard("quit")  # LeRobot ends a successful episode with both
        axes = ("delta_x", "delta_y", "delta_z")
        twist = [float(np.clip(action.get(k, 0.0), -1, 1)) for k in axes]
        gripper = float(action.get("gripper", 1.0)) - 1.0
        return DeviceState((*twist, 0.0, 0.0, 0.0), gripper, frozenset(events))

    def close(self) -> None:
        self.teleop.disconnect()


class SpaceMouseDevice:
    """A 3Dconnexion SpaceMouse (six axes; left button closes, right opens the gripper)."""

    name = "spacemouse"

    def __init__(self) -> None:
        try:
            import pyspacemouse
        except ImportError:
            raise ValueError(
                "the spacemouse device needs pyspacemouse: pip install pyspacemouse"
            ) from None
        if not pyspacemouse.open():
            raise ValueError("no SpaceMouse found (is it plugged in and readable? docs/teleop.md)")
        self._mouse = pyspacemouse

    def read(self, t: float) -> DeviceState:
        s = self._mouse.read()
        twist = tuple(float(np.clip(v, -1, 1)) for v in (s.x, s.y, s.z, s.roll, s.pitch, s.yaw))
        buttons = list(getattr(s, "buttons", ()))
        gripper = -1.0 if buttons[:1] == [1] else (1.0 if buttons[1:2] == [1] else 0.0)
        return DeviceState(twist, gripper)

    def close(self) -> None:
        self._mouse.close()


#: The keyboard's layout: held keys and the twist or gripper they ask for (LeRobot's end-effector
#: layout: arrows x and y, shifts z, ctrls the gripper), and the keys that send events.
KEYS_HELD = {
    "up": (1, -1.0), "down": (1, 1.0), "left": (0, 1.0), "right": (0, -1.0),
    "shift": (2, -1.0), "shift_r": (2, 1.0), "ctrl_r": (6, 1.0), "ctrl_l": (6, -1.0),
}  # fmt: skip
KEYS_EVENTS = {
    "space": "start", "s": "save", "r": "discard", "n": "reset", "q": "quit", "a": "switch_arm",
}  # fmt: skip


class KeyboardDevice:
    """The keyboard through ``pynput`` with LeRobot's end-effector layout (:data:`KEYS_HELD`)
    plus :data:`KEYS_EVENTS`. (LeRobot 0.4's ``KeyboardEndEffectorTeleop`` keeps only keys with
    a character, so its arrows, shifts and ctrls move nothing; this reads the same layout.)"""

    name = "keyboard"

    def __init__(self, listen: bool = True) -> None:
        self._held: set[str] = set()
        self._events: set[str] = set()
        self._listener = None
        if listen:
            try:
                from pynput import keyboard
            except ImportError as exc:
                msg = f"the keyboard device needs pynput and a display ({exc})"
                raise ValueError(msg) from None
            self._listener = keyboard.Listener(
                on_press=lambda k: self.press(_key_name(k)),
                on_release=lambda k: self.release(_key_name(k)),
            )
            self._listener.start()

    def press(self, key: str) -> None:
        if key in KEYS_HELD:
            self._held.add(key)
        elif key in KEYS_EVENTS:
            self._events.add(KEYS_EVENTS[key])

    def release(self, key: str) -> None:
        self._held.discard(key)

    def read(self, t: float) -> DeviceState:
        values = [0.0] * 7
        for key in self._held:
            axis, sign = KEYS_HELD[key]
            values[axis] = sign
        events, self._events = frozenset(self._events), set()
        return DeviceState(tuple(values[:6]), values[6], events)

    def close(self) -> None:
        if self._listener is not None:
            self._listener.stop()


def _key_name(key: Any) -> str:
    """A pynput key as :data:`KEYS_HELD` / :data:`KEYS_EVENTS` name it."""
    char = getattr(key, "char", None)
    return char.lower() if isinstance(char, str) else str(getattr(key, "name", key))


def make_device(name: str) -> Device:
    """The device called ``name`` (:data:`DEVICES`), or ValueError naming the known ones."""
    if name.startswith("script:"):
        return ScriptedDevice(name.removeprefix("script:"))
    if name == "keyboard":
        return KeyboardDevice()
    if name == "gamepad":
        return LeRobotDevice(_lerobot_teleop(name), name)
    if name == "spacemouse":
        return SpaceMouseDevice()
    raise ValueError(f"unknown device {name!r}; known: {', '.join(DEVICES)}")


def _lerobot_teleop(name: str) -> Any:
    try:
        from lerobot.teleoperators.gamepad import GamepadTeleop, GamepadTeleopConfig

        return GamepadTeleop(GamepadTeleopConfig(use_gripper=True))
    except ImportError as exc:
        raise ValueError(f"the {name} device needs LeRobot's teleoperators ({exc})") from None


__all__ = [
    "DEVICES",
    "EVENTS",
    "KEYS_EVENTS",
    "KEYS_HELD",
    "Device",
    "DeviceState",
    "KeyboardDevice",
    "LeRobotDevice",
    "ScriptedDevice",
    "SpaceMouseDevice",
    "make_device",
]
