"""Dynamic tossing (the paper's Dynamic Tossing): throw a cube into a bin beyond reach."""

from __future__ import annotations

from typing import ClassVar

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.docstrings import documented
from ec2c_gym.envs.versions import version_history
from ec2c_gym.tasks.hidden import hidden_section
from ec2c_gym.tasks.toss import TossTask


@documented
class TossEnv(EC2CEnv):
    """Grasp a 40 mm cube and throw it into a bin placed beyond the arm's reach.

    ## Description
    A single ARX-R5-like arm (position servos with finite gains and torque limits, 90 % gravity
    compensation, 30 ms command latency) grasps a 60 g, 40 mm cube from the table and throws
    it into an open bin (inner 0.22 x 0.22 m, walls 0.07 m high) whose centre lies 0.90 to
    1.00 m in front of the base, beyond the arm's reach (about 0.70 m from the shoulder: the
    bin's near wall is at least 0.79 m away). Nothing can be placed: the cube must leave the
    hand with the right velocity at the right moment. The command latency and the servo lag
    mean that the executed swing trails the commanded one by several centimetres, and the
    gripper opens 30 ms after it is told to, so release timing and a smooth, continuous
    command (no stop before release) decide where the cube lands: the paper's velocity
    continuity under latency. The cube leaves the hand at 1.5 to 1.9 m/s and reaches the bin at
    under 3 m/s, i.e. under 6.5 mm per 480 Hz physics step: less than the bin's 15 mm walls and
    the 40 mm cube, so it cannot tunnel through them. (The servo torque limits cap the swing:
    commanded lines faster than about 3 m/s are not followed.)

    ## Action Space
    As in every EC2C env (extrinsic XYZ roll-pitch-yaw; identity = gripper pointing down,
    fingers along y). Commands outside the workspace are clipped and flagged in
    ``info["command_clipped"]``.

    ## Observation Space
    The cube and the bin as the head camera sees them: its extrinsic error (0.5 degrees, 3 mm
    per axis, per episode) moves the cube and the bin together, plus 1 mm of jitter on positions
    and 9 mm/s on the velocity; the bin's centre is that of its floor. The paper uses
    ``obs_history=9`` for this dynamic task.

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, gripper 20 mm open). The
    cube rests on the table, uniform in ``(0.28, -0.10) +- 0.02`` m with a yaw uniform in
    +-0.3 rad; the bin centre is uniform in ``(0.95, 0.0) +- (bin_range, bin_range)`` m.

    ## Episode End
    Terminated on success: the cube's centre inside the bin's inner footprint and below its rim,
    at rest (speed under 0.05 m/s and 0.5 rad/s), after the arm has held it (``grasped`` is
    sticky for the success: a cube swatted off the table into the bin does not count). A cube
    that has come to rest anywhere else is not a success (the episode runs on until it is
    truncated).

    ## Arguments
    ``object_mass`` (kg, in [0.01, 0.3]) and ``bin_range`` (m, in [0, 0.08]: half-range of the
    bin centre's uniform randomisation along x and y).
    """

    __doc__ += hidden_section(TossTask.hidden)
    __doc__ += version_history(v1="only a held cube lands.")

    #: The Rewards table's value per step of each term (the weights are the task's).
    reward_doc: ClassVar[dict[str, str]] = {
        "reach": "closeness(TCP to the cube, 0.1 m); 1 once the cube has been held",
        "grasp": "1 while the cube is held 1 cm up (both fingers touch it, open at least half "
        "its width)",
        "toward": "once held: closeness(cube to 0.1 m above the bin centre, 0.2 m)",
        "inside": "1 while the cube is inside the bin's footprint below its rim",
        "success": "1 when a thrown cube rests in the bin (the episode then ends)",
    }
    #: The meaning of each ``info["stages"]`` key.
    stage_doc: ClassVar[dict[str, str]] = {
        "grasped": "the cube between both fingers, at least 1 cm above its rest, now",
        "in_bin": "the cube's centre inside the bin's inner footprint, between its floor and "
        "its rim",
        "resting": "the cube slower than 0.05 m/s and 0.5 rad/s, wherever it is",
        "landed": "in the bin and resting, after the arm has held it (``is_success``)",
    }

    task_class: ClassVar[type[TossTask]] = TossTask
    task: TossTask
