"""Bimanual microwave sequence: press the stiff button, place the object inside, close the door."""

from __future__ import annotations

from typing import ClassVar

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.versions import version_history
from ec2c_gym.tasks.hidden import hidden_section
from ec2c_gym.tasks.microwave import MicrowaveTask


class MicrowaveEnv(EC2CEnv):
    """Two arms open a latched microwave, put an object inside and close it again.

    ## Description
    The paper's long-horizon bimanual task. A stiff button (preloaded spring, about 10 N to
    trigger) on the microwave's control panel releases the door latch; a hinge spring then swings
    the door open. The object on the table must be grasped, placed inside, and the door pushed
    shut until it latches again. The button stage tests whether a policy keeps the operator's
    contact-generating command offset: the arm's execution stops at the button surface, and
    replaying it as a command never reaches the trigger depth. Each arm works in its own base
    frame (no common calibration, as in the paper): the right arm (bases at y = -0.25 m) presses
    the button and places the object, the left arm (y = +0.25 m) closes the door.

    ## Action Space
    ``Box(14,)`` float64: ``[left, right]``, each the commanded TCP pose
    ``[x, y, z, roll, pitch, yaw, gripper_width]`` in that arm's own base frame (m, rad, m),
    clipped to the workspace and flagged as for every EC2C env.

    ## Observation Space
    As every EC2C env with 14 values per tick and stream (left arm first); ``task_state`` (9,)
    in the world (table) frame: object position (3) and quaternion (4), button depth (m, exact)
    and door angle (rad), as the scene's ``head`` camera (fixed to the world between the arms)
    sees them: its extrinsic error (0.5 degrees, 3 mm per axis, per episode) moves the object,
    the door's angle is relative to the oven and keeps only its 0.02 rad jitter; see
    ``ec2c_gym.tasks.perception``. Cameras: ``left/wrist``, ``right/wrist``, ``head``.

    ## Rewards
    The sum of the weighted terms below; weights, ``sparse_reward`` and the
    ``info["reward_<term>"]`` entries as :mod:`ec2c_gym.tasks.reward` describes.
    ``closeness(d, s) = 1 - tanh(d / s)``.

    ============  ======  ==========================================================
    term          weight  value per step
    ============  ======  ==========================================================
    reach_button  1       closeness(right TCP to the button, 0.1 m); 1 once the door
                          has opened
    button        1       button depth / trigger depth (5.5 mm), up to 1; 1 once the
                          door has opened
    open          2       1 once the door has opened (sticky)
    reach_object  1       closeness(right TCP to the object, 0.1 m); 1 once it has
                          been grasped
    grasp         1       1 while the right gripper holds the object 2 cm up (both
                          fingers touch it, open at least half its width)
    carry         2       once grasped: closeness(object to the cavity's centre, 0.2
                          m)
    place         3       1 while the object lies in the cavity, released
    close         2       door opened and object inside: 1 - door angle / 0.5 rad
                          (clipped)
    closed        3       1 once the door has latched again (sticky)
    success       10      1 when all four stages hold (the episode then ends)
    ============  ======  ==========================================================

    ## Starting State
    Both arms at ``home``; door shut and latched; object (3 x 3 x 5 cm, 60 g) uniform in
    ``(0.22, -0.33) +- 0.02`` m on the table.

    ## Episode End
    Terminated on success: the door, opened at least 0.5 rad, is latched again with the object
    resting inside the cavity. Truncated after 30 s (1800 steps) or on a physics instability.

    ## Arguments
    The controller and observation knobs of every EC2C env (applied to both arms), plus
    ``object_mass`` (kg, default 0.06).
    """

    __doc__ += hidden_section(MicrowaveTask.hidden)
    __doc__ += version_history()

    task_class: ClassVar[type[MicrowaveTask]] = MicrowaveTask
    task: MicrowaveTask
