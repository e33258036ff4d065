"""A person at the controls: input devices and the live operator in MuJoCo's viewer."""

from ec2c_gym.teleop.devices import (
    DEVICES,
    EVENTS,
    Device,
    DeviceState,
    KeyboardDevice,
    LeRobotDevice,
    ScriptedDevice,
    SpaceMouseDevice,
    make_device,
)
from ec2c_gym.teleop.live import EndOnRequest, LiveOperator, Viewer, script_from_commands

__all__ = [
    "DEVICES",
    "EVENTS",
    "Device",
    "DeviceState",
    "EndOnRequest",
    "KeyboardDevice",
    "LeRobotDevice",
    "LiveOperator",
    "ScriptedDevice",
    "SpaceMouseDevice",
    "Viewer",
    "make_device",
    "script_from_commands",
]
