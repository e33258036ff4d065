"""The task layer: each task written once, driven by the single and the vector env.

``ec2c_gym.tasks.<task>`` holds one task: its :class:`Task` (names, randomisation, the
observer's belief, the hidden variation) and, at the module's end, its env class. This
``__init__`` imports the task base alone: the env base imports it, and the task modules import
the env base.
"""

from ec2c_gym.tasks.base import Evaluation, Task, TaskRecord

__all__ = ["Evaluation", "Task", "TaskRecord"]
