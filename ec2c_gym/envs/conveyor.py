"""Conveyor weight sorting (the paper's Conveyor Weight Sorting): mass from the arm's response."""

from __future__ import annotations

from typing import ClassVar

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.versions import version_history
from ec2c_gym.tasks.conveyor import ConveyorSortTask
from ec2c_gym.tasks.hidden import hidden_section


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
    ``Box(7,)`` float64: the commanded TCP pose in the arm's base frame,
    ``[x, y, z, roll, pitch, yaw, gripper_width]`` (m, rad, m). Roll-pitch-yaw is extrinsic XYZ;
    the identity orientation points the gripper straight down with the fingers opening along y
    (along the belt). Commands outside the workspace (``robot.constants.WORKSPACE_LOW/HIGH``)
    are clipped and flagged in ``info["command_clipped"]``. Non-finite or wrongly shaped actions
    raise ``ValueError``. The belt is not commanded: it runs at ``conveyor_speed``.

    ## Observation Space
    A ``Dict``: ``execution`` and/or ``command`` (``(obs_history, 7)``, as ``obs_mode`` selects),
    ``state`` (the window flattened per tick in the paper's order ``[E, C]``),
    ``task_state`` (16: box position (3) and quaternion w,x,y,z (4), box linear velocity (3),
    light-bin centre (3), heavy-bin centre (3); the box as the head camera sees it: its
    extrinsic error (0.5 degrees, 3 mm per axis, per episode), 1 mm of jitter on the position
    and 9 mm/s on the velocity; the bins, placed by the experimenter, exact; never the mass; see
    ``ec2c_gym.tasks.perception``) and, with ``cameras``, ``images`` (uint8 RGB; the box is
    rendered identically whatever its mass). The paper uses ``obs_history=9`` for this task.

    ## Rewards
    The sum of the weighted terms below; weights, ``sparse_reward`` and the
    ``info["reward_<term>"]`` entries as :mod:`ec2c_gym.tasks.reward` describes.
    ``closeness(d, s) = 1 - tanh(d / s)``.

    ============  ======  ==========================================================
    term          weight  value per step
    ============  ======  ==========================================================
    reach         1       closeness(TCP to the box centre, 0.1 m); 1 once the box
                          has been carried
    grasp         1       1 while the box is held (both fingers touch it, open at
                          least half its width)
    lift          1       while held: the box's lift above the belt / 10 cm, up
                          to 1
    carry         2       while held 2 cm up: closeness(box to its correct bin,
                          horizontally, 0.2 m)
    place         3       1 while a carried box lies in a bin
    success       10      1 when it lies in the correct bin (the episode then ends)
    ============  ======  ==========================================================

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, pointing down, gripper
    20 mm open). The box rests on the belt with its centre uniform in y in [0.14, 0.22] m and in
    x in 0.32 +- 0.01 m, moving with the belt. Its mass is one of ``object_masses`` with equal
    probability (``reset(options={"heavy": True})`` forces the heavy one; the rest of the scene is
    drawn as for the same seed either way).

    ## Episode End
    Terminated on success: the box lies inside the correct bin (below its rim, not held by the
    gripper). Truncated after 10 s (600 steps, registered ``max_episode_steps``) or when the
    physics becomes unstable (``info["physics_unstable"]``).

    ``info["stages"]`` scores the paper's Table 4: ``grasped`` (Grasp: the box is lifted at least
    2 cm off the belt between both fingers), ``placed`` (Place: it lies in either bin) and
    ``sorted`` (Sort: it lies in the bin for its mass; ``is_success``). Later stages imply the
    earlier ones: a box counts as placed only if the arm carried it (``grasped`` is sticky), so
    one knocked off the belt into a bin is neither placed nor sorted.

    ## Arguments
    The controller and observation knobs of every EC2C env (``obs_mode="EC"``,
    ``obs_history=1``, ``cameras=()``, ``image_size=(96, 96)``, ``task_state=True``,
    ``gain_scale=1.0``, ``gravcomp_scale=0.9``, ``command_delay=0.03`` s,
    ``payload_mass=0.0`` kg, ``render_mode=None``), plus ``conveyor_speed`` (m/s, default 0.08,
    in [0, 0.1]) and ``object_masses`` (kg, ``(light, heavy)``, default ``(0.05, 0.35)``, each in
    [0.01, 1.0], light < heavy).
    """

    __doc__ += hidden_section(ConveyorSortTask.hidden)
    __doc__ += version_history(v1="only a carried box is placed.")

    task_class: ClassVar[type[ConveyorSortTask]] = ConveyorSortTask
    task: ConveyorSortTask
