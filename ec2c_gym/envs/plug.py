"""Two-prong plug insertion, clear and blind (the paper's Plug (Clear) / Plug (Blind))."""

from __future__ import annotations

from typing import ClassVar

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.docstrings import documented
from ec2c_gym.envs.versions import version_history
from ec2c_gym.tasks.hidden import hidden_section
from ec2c_gym.tasks.plug import PlugBlindTask, PlugTask


@documented
class PlugEnv(EC2CEnv):
    """Grasp a two-prong plug from its holder and insert it into a tight socket.

    ## Description
    A single ARX-R5-like arm (position servos with finite gains, 90 % gravity compensation and
    30 ms command latency by default) must pick a 40 g plug out of a holder on the table and
    insert both of its 4 mm square prongs into the 5 mm square holes of a socket faceplate
    (0.5 mm clearance per side; the prongs' tips are chamfered over 1 mm, a lead-in). The plug
    only stays in the fingers if the gripper is commanded narrower than the plug (the clamping
    force comes from that offset), and the prongs only go in if the command is pushed beyond
    the socket floor: the paper's force-producing command offsets. ``EC2C-PlugBlind`` gives the
    plug a wide flange that covers the holes near the faceplate, and from then on the
    task-state's hole position is off by a few millimetres.

    ## Action Space
    Roll-pitch-yaw is extrinsic XYZ; the identity orientation points the gripper straight down
    with the fingers opening along y. Commands outside the workspace
    (``ec2c_gym.robot.constants.WORKSPACE_LOW/HIGH``) are clipped and flagged in
    ``info["command_clipped"]``. Non-finite or wrongly shaped actions raise ``ValueError``.

    ## Observation Space
    The task state is what the wrist camera sees: its hand-eye calibration error (0.3 degrees,
    1 mm per axis, per episode) moves the plug and the holes together, so their relative
    position is as good as the 0.3 mm jitter; in PlugBlind the hole centre carries a further
    per-episode error of 2-4 mm once a prong tip is within 2 cm of the faceplate.

    ## Starting State
    The arm at its ``home`` keyframe (TCP 0.25 m forward, 0.15 m up, pointing down, gripper
    20 mm open). Socket centre uniform in ``(0.32, -0.08) +- socket_range`` (m) and its yaw in
    ``+- socket_yaw_range`` (rad, the holes turn with it); holder and plug
    uniform in ``(0.28, 0.10) +- 0.02`` m.

    ## Episode End
    Terminated on success: both prong tips at least 12 mm below the faceplate top and inside
    their holes.

    ## Arguments
    ``plug_mass`` (kg), ``socket_range`` (m), ``socket_yaw_range`` (rad) and ``prong_chamfer``
    (m, up to 0.0016; 0 is v7's flat-ended prongs): a 45-degree chamfer at each prong's tip, a
    lead-in that lets a tip slide in from up to about 0.5 mm plus the chamfer off its hole.
    """

    __doc__ += hidden_section(PlugTask.hidden)
    __doc__ += version_history(
        v8="the prongs' tips are chamfered at 45 degrees over 1 mm (``prong_chamfer``; 0 gives "
        "v7's flat-ended prongs), the lead-in of real pins' rounded tips: a tip that arrives up "
        "to about 1.5 mm off its hole per axis slides in where a flat one stopped at 0.5 mm. "
        "Scenes, observations, rewards and the operators are as in v7."
    )

    #: The Rewards table's value per step of each term (the weights are the task's).
    reward_doc: ClassVar[dict[str, str]] = {
        "reach": "closeness(TCP to the plug's grasp point, 0.1 m)",
        "grasp": "1 while the plug is held (both fingers touch it, open at least half its width)",
        "lift": "while held: the plug's lift above its rest, / 5 cm, up to 1",
        "align": "while held: closeness(prong-tip centre to 2 mm above the holes, 2 cm)",
        "insert": "insertion depth of the shallower prong / 12 mm, up to 1",
        "success": "1 when inserted (the episode then ends)",
    }
    #: The meaning of each ``info["stages"]`` key.
    stage_doc: ClassVar[dict[str, str]] = {
        "grasped": "the plug between both fingers, at least 1 cm above its rest (or inserted)",
        "aligned": "the prong tips' centre within 2.5 mm of the holes' centre across the "
        "faceplate, both tips less than 5 mm above it (or inserted)",
        "inserted": "both prong tips at least 12 mm deep in their holes (``is_success``)",
    }

    task_class: ClassVar[type[PlugTask]] = PlugTask
    task: PlugTask


@documented
class PlugClearEnv(PlugEnv):
    pass


@documented
class PlugBlindEnv(PlugEnv):
    task_class: ClassVar[type[PlugTask]] = PlugBlindTask
