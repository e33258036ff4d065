"""Bimanual microwave sequence: press the stiff button, place the object inside, close the door."""

from __future__ import annotations

from typing import ClassVar

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.docstrings import documented
from ec2c_gym.envs.versions import version_history
from ec2c_gym.tasks.hidden import hidden_section
from ec2c_gym.tasks.microwave import MicrowaveTask


@documented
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
    Clipped to the workspace and flagged as for every EC2C env.

    ## Observation Space
    The task state is in the world (table) frame, as the scene's ``head`` camera (fixed to the
    world between the arms) sees it: its extrinsic error (0.5 degrees, 3 mm per axis, per
    episode) moves the object; the door's angle is relative to the oven and keeps only its
    jitter; the button's depth (m) is exact. Cameras: ``left/wrist``, ``right/wrist``,
    ``head``.

    ## Starting State
    Both arms at ``home``; door shut and latched; object (3 x 3 x 5 cm, 60 g) uniform in
    ``(0.22, -0.33) +- 0.02`` m on the table.

    ## Episode End
    Terminated on success: the door, opened at least 0.5 rad, is latched again with the object
    resting inside the cavity.

    ## Stages
    The paper's Table 3; success is all four.

    ## Arguments
    The env's keywords apply to both arms; ``object_mass`` (kg, in [0.01, 0.5]).
    """

    __doc__ += hidden_section(MicrowaveTask.hidden)
    __doc__ += version_history()

    #: The Rewards table's value per step of each term (the weights are the task's).
    reward_doc: ClassVar[dict[str, str]] = {
        "reach_button": "closeness(right TCP to the button, 0.1 m); 1 once the door has opened",
        "button": "button depth / trigger depth (5.5 mm), up to 1; 1 once the door has opened",
        "open": "1 once the door has opened (sticky)",
        "reach_object": "closeness(right TCP to the object, 0.1 m); 1 once it has been grasped",
        "grasp": "1 while the right gripper holds the object 2 cm up (both fingers touch it, "
        "open at least half its width)",
        "carry": "once grasped: closeness(object to the cavity's centre, 0.2 m)",
        "place": "1 while the object lies in the cavity, released",
        "close": "door opened and object inside: 1 - door angle / 0.5 rad (clipped)",
        "closed": "1 once the door has latched again (sticky)",
        "success": "1 when all four stages hold (the episode then ends)",
    }
    #: The meaning of each ``info["stages"]`` key.
    stage_doc: ClassVar[dict[str, str]] = {
        "open": "the door has opened past 0.5 rad (sticky)",
        "grasp": "the object has been lifted 2 cm between both fingers of the right gripper "
        "(sticky)",
        "place": "the object lies inside the cavity, touched by neither gripper, now",
        "close": "the door has latched again after opening (sticky)",
    }

    task_class: ClassVar[type[MicrowaveTask]] = MicrowaveTask
    task: MicrowaveTask
