"""Conveyor weight sorting (the paper's Conveyor Weight Sorting): mass from the arm's response."""

from __future__ import annotations

from typing import ClassVar

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.docstrings import documented
from ec2c_gym.envs.versions import version_history
from ec2c_gym.tasks.conveyor import ConveyorSortTask
from ec2c_gym.tasks.hidden import hidden_section


@documented
class ConveyorSortEnv(EC2CEnv):
    """Grasp a 50 g or 350 g box from a moving conveyor and drop it into the bin for its mass.

    ## Description
    A single ARX-R5-like arm (position servos with finite gains, 90 % gravity compensation and
    30 ms command latency by default) faces a conveyor that runs along its base y axis at
    x = 0.32 m, from its left (+y) to its right (-y), at ``conveyor_speed`` (default 8 cm/s).
    Each episode one box (40 x 35 x 50 mm) arrives on the belt; it weighs 50 g or 350 g
    (``object_masses``, drawn with equal probability per episode) and looks exactly the same
    either way. The arm must grasp the moving box (the gripper commanded narrower than the box,
    so that the servo clamps it), lift it and drop it into the bin for its mass: the **light
    bin** (blue, at (0.48, +0.12) m, the robot's left) or the **heavy bin** (red, at
    (0.48, -0.12) m, its right). Nothing in the observation reveals the mass except the arm's own
    response: the heavier box makes the execution sag further below the command while it is
    lifted (the paper's vertical mismatch peak, ``info["mismatch"][2]``).

    The conveyor is physical: the belt surface is a 1.6 m slab on a slide joint driven by a stiff
    velocity actuator (``belt_drive``); the box rests on it and is carried by friction alone, so
    it moves with the belt while it lies on it and stops being carried once it is lifted.

    ## Action Space
    Roll-pitch-yaw is extrinsic XYZ; the identity orientation points the gripper straight down
    with the fingers opening along y (along the belt). Commands outside the workspace
    (``robot.constants.WORKSPACE_LOW/HIGH``) are clipped and flagged in
    ``info["command_clipped"]``. Non-finite or wrongly shaped actions raise ``ValueError``. The
    belt is not commanded: it runs at ``conveyor_speed``.

    ## Observation Space
    The box as the head camera sees it: its extrinsic error (0.5 degrees, 3 mm per axis, per
    episode), 1 mm of jitter on the position and 9 mm/s on the velocity; the bins' centres,
    placed by the experimenter, exact; never the mass. With ``cameras``, the box is rendered
    identically whatever its mass. The paper uses ``obs_history=9`` for this task.

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, pointing down, gripper
    20 mm open). The box rests on the belt with its centre uniform in y in [0.14, 0.22] m and in
    x in 0.32 +- 0.01 m, moving with the belt. Its mass is one of ``object_masses`` with equal
    probability (``reset(options={"heavy": True})`` forces the heavy one; the rest of the scene is
    drawn as for the same seed either way).

    ## Episode End
    Terminated on success: the box lies inside the correct bin (below its rim, not held by the
    gripper).

    ## Stages
    The stages score the paper's Table 4 (Grasp, Place, Sort). Later stages imply the earlier
    ones: a box counts as placed only if the arm carried it (``grasped`` is sticky), so one
    knocked off the belt into a bin is neither placed nor sorted.

    ## Arguments
    ``conveyor_speed`` (m/s, in [0, 0.1]) and ``object_masses`` (kg, ``(light, heavy)``, each in
    [0.01, 1.0], light < heavy).
    """

    __doc__ += hidden_section(ConveyorSortTask.hidden)
    __doc__ += version_history(v1="only a carried box is placed.")

    #: The Rewards table's value per step of each term (the weights are the task's).
    reward_doc: ClassVar[dict[str, str]] = {
        "reach": "closeness(TCP to the box centre, 0.1 m); 1 once the box has been carried",
        "grasp": "1 while the box is held (both fingers touch it, open at least half its width)",
        "lift": "while held: the box's lift above the belt / 10 cm, up to 1",
        "carry": "while held 2 cm up: closeness(box to its correct bin, horizontally, 0.2 m)",
        "place": "1 while a carried box lies in a bin",
        "success": "1 when it lies in the correct bin (the episode then ends)",
    }
    #: The meaning of each ``info["stages"]`` key.
    stage_doc: ClassVar[dict[str, str]] = {
        "grasped": "the box has been lifted at least 2 cm off the belt between both fingers",
        "placed": "it lies in either bin, below the rim and released",
        "sorted": "it lies in the bin for its mass (``is_success``)",
    }

    task_class: ClassVar[type[ConveyorSortTask]] = ConveyorSortTask
    task: ConveyorSortTask
