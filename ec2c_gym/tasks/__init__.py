"""The task layer: each task written once, driven by the single and the vector env."""

from ec2c_gym.tasks.base import Evaluation, Task, TaskRecord
from ec2c_gym.tasks.conveyor import ConveyorSortTask
from ec2c_gym.tasks.microwave import MicrowaveTask
from ec2c_gym.tasks.plug import PlugBlindTask, PlugTask
from ec2c_gym.tasks.toss import TossTask
from ec2c_gym.tasks.wipe import WipeTask

__all__ = [
    "ConveyorSortTask",
    "Evaluation",
    "MicrowaveTask",
    "PlugBlindTask",
    "PlugTask",
    "Task",
    "TaskRecord",
    "TossTask",
    "WipeTask",
]
