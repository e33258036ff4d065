"""Surface wiping (the paper's Surface Wiping): erase ink from an unsecured microwave body."""

from __future__ import annotations

from typing import ClassVar

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.docstrings import documented
from ec2c_gym.envs.versions import version_history
from ec2c_gym.tasks.hidden import hidden_section
from ec2c_gym.tasks.wipe import WipeTask


@documented
class WipeEnv(EC2CEnv):
    """Erase ink marks from the top of an unsecured microwave body with a held wiper.

    ## Description
    A single ARX-R5-like arm holds a wiper (a handle between its fingers and a 40 x 50 mm
    sponge pad 46 mm below the TCP). Ink marks cover part of a 90 x 120 mm patch of the top of a
    compact 3.5 kg microwave body (0.24 x 0.36 x 0.12 m) that stands free on the table (plastic
    feet, friction 0.3: about 10 N sideways, plus 0.3 times any downward push, makes it slide).
    A mark cell (15 mm) is erased only under a sustained wipe: the pad slides over it (between
    1 and 50 cm/s relative to the top, ``SLIDE_SPEED`` / ``SLIDE_SPEED_MAX``) after pressing
    flat on the top (tilted by at most 20 degrees, ``PAD_TILT_MAX_RAD``) with a normal force
    between 10 N (``ERASE_FORCE_N``) and 60 N (``ERASE_FORCE_MAX_N``) for at least 0.1 s without
    a break (``ERASE_HOLD_S``), the force measured from the pad's contact (``wipe_pad_contact``
    sensor, net force along the top's normal). A strike (a brief hit, or pressing harder than a
    person wipes) erases nothing. The lower threshold sits just above what the servo's gravity sag
    alone produces: a pad commanded exactly at the surface presses with about 3 N at rest and
    up to 9 N in stick-slip transients while it slides, and erases nothing. The command must go
    below the surface (the paper's press-then-move strategy) so that the servo's offset
    produces the force: about 1 N per millimetre of vertical mismatch. The pad's friction (0.6)
    drags the body along when the pad presses harder than about 35 N: pushed more than 30 mm,
    the episode fails.

    The wiper is welded to the TCP (a stiff weld constraint created with the scene), not
    grasped: grasping is not what this task tests (Plug and Toss do), and a firmly held sponge
    does not slip or rotate in the hand of the paper's operator. Its 100 g are unknown to the
    servo's gravity compensation, like a payload. The weld carries the pad's load;
    ``info["tcp_wrench"]`` includes the wiper's contacts through the scene's ``tool_contact``
    sensor, and :meth:`pad_force` gives the pad's contact force alone.

    ## Action Space
    As in every EC2C env. The gripper width only moves the fingers (they do not collide with the
    welded wiper).

    ## Observation Space
    The body and the ink as the head camera sees them: its extrinsic error (0.5 degrees, 3 mm
    per axis, per episode) moves both together, plus 1 mm of jitter. The ink's centroid is that
    of the remaining ink, in the base frame (the patch centre once all is erased); the fraction
    of ink remaining is exact. With ``cameras``, the ink cells are visible and erased cells
    vanish.

    ## Starting State
    The arm holding the wiper with the TCP at ``(0.20, 0.0, 0.23)`` m, pointing down, in front of
    and above the microwave (not the ``home`` keyframe, whose wiper would be inside the body;
    the command is initialised there). The microwave body at ``(0.37, 0.0) +- (0.015, 0.03)`` m
    with a yaw uniform in +-0.15 rad; 2 to 4 round ink blots (radius 15 to 30 mm, uniform over
    the patch) mark between 4 and all 48 cells; its top is at z = 0.125 m.

    ## Episode End
    Terminated on strict success (every marked cell erased) or on failure (the body's centre
    moved more than 30 mm on the table: ``info["stages"]["pushed_away"]``).

    ## Stages
    ``is_success`` is ``strict`` and not ``pushed_away``. :meth:`fraction_erased` and
    :meth:`displacement` give the scores.

    ## Arguments
    ``microwave_mass`` (kg, in [1, 10]), ``wiper_mass`` (kg, in [0.02, 0.5]) and
    ``erase_force`` (N, in [2, 30]: the lower erase threshold, swept by the studies).
    """

    __doc__ += hidden_section(WipeTask.hidden)
    __doc__ += version_history(
        v1="Wipe erases only under a sustained wipe (10-60 N, pad flat, for 0.1 s while "
        "sliding at 1-50 cm/s)."
    )

    #: The Rewards table's value per step of each term (the weights are the task's).
    reward_doc: ClassVar[dict[str, str]] = {
        "reach": "closeness(pad centre to the remaining ink's centroid on the top, 0.1 m)",
        "press": "pad flat, at most 60 N: normal force / erase_force, up to 1",
        "erase": "the fraction of the ink erased",
        "shift": "the body's displacement on the table / 30 mm (the failure limit)",
        "success": "1 when all ink is erased with the body in place (the episode then ends)",
    }
    #: The meaning of each ``info["stages"]`` key.
    stage_doc: ClassVar[dict[str, str]] = {
        "pressing": "the pad's normal force at least ``erase_force`` now",
        "effective": "less than 50 % of the ink left",
        "strict": "all the ink erased",
        "pushed_away": "the body's centre moved more than 30 mm on the table (sticky; the "
        "episode fails)",
    }

    task_class: ClassVar[type[WipeTask]] = WipeTask
    task: WipeTask
