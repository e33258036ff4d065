"""Names of the robot's MJCF elements and the fixed facts of the arm, in one place.

Every name used to look up a joint, actuator, site, body, sensor or camera lives here and is
resolved to ids once, when an :class:`~ec2c_gym.robot.arm.Arm` is built. A bimanual scene prefixes
each arm's names (``"left/"``, ``"right/"``); single-arm scenes use no prefix.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

#: Folder of the MJCF files shipped inside the package.
MJCF_DIR: Path = Path(str(resources.files("ec2c_gym") / "assets" / "mjcf"))

ARM_JOINTS: tuple[str, ...] = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
FINGER_JOINTS: tuple[str, str] = ("finger_left", "finger_right")
#: Actuators carry the names of the joints they drive.
ARM_ACTUATORS: tuple[str, ...] = ARM_JOINTS
FINGER_ACTUATORS: tuple[str, str] = FINGER_JOINTS
#: Bodies whose weight the servo's gravity compensation knows (scaled by ``gravcomp_scale``).
COMPENSATED_BODIES: tuple[str, ...] = (
    "link1",
    "link2",
    "link3",
    "link4",
    "link5",
    "link6",
    "link7",
    "link8",
)
BASE_BODY = "base"
WRIST_BODY = "link6"
PAYLOAD_BODY = "payload"
PAYLOAD_GEOM = "payload_visual"
TCP_SITE = "tcp"
TCP_CONTACT_SENSOR = "tcp_contact"
#: Optional contact sensor (reduce="netforce", data="found force torque pos") that a task adds
#: for a tool held rigidly at the TCP but not part of the robot's body tree (e.g. a welded
#: wiper); its wrench is added to ``info["tcp_wrench"]``.
TOOL_CONTACT_SENSOR = "tool_contact"
WRIST_CAMERA = "wrist"
HEAD_CAMERA = "head"
#: Geoms whose pixels make up the gripper in segmentation renders.
FINGER_PADS: tuple[str, str] = ("finger_left_pad", "finger_right_pad")

#: Values per arm in a pose: x, y, z (m), roll, pitch, yaw (rad), gripper width (m).
POSE_DIM = 7
#: Values per arm in a wrench: force (N) then torque (N m).
WRENCH_DIM = 6
GRIPPER_MAX_WIDTH_M = 0.088
#: The ARX SDK's joint velocity limits (rad/s, joints 1-6): the joint targets move at most this
#: fast (ec2c_gym._core.ArmStack.set_joint_velocity_limits), and the drives' velocity envelope
#: in arx_r5.xml (controller Vmax) holds the joints near them (tests/test_controller.py).
JOINT_VELOCITY_LIMITS_RAD_S: tuple[float, ...] = (4.0, 4.0, 4.5, 4.5, 5.0, 5.0)

#: The joint encoders behind the measured pose E: quantisation step (rad) of the arm joints'
#: readings and the std of their white noise (rad), one count. Assumed 14-bit single-turn
#: magnetic encoders at the joint output (2 pi / 2**14 = 0.38 mrad), the class of sensor the
#: low-cost joint motors of such arms carry; no ARX datasheet at hand states it, so it is an
#: env keyword (``encoder_resolution``, ``encoder_noise``) that studies sweep. The finger
#: joints (the gripper width) are read exactly.
ENCODER_RESOLUTION_RAD: float = 2.0 * math.pi / 2**14
ENCODER_NOISE_RAD: float = ENCODER_RESOLUTION_RAD
#: Ring-buffer length of the actuators' control history (arx_r5.xml ``nsample``).
CTRL_HISTORY_SAMPLES = 96

#: Documented command workspace per arm, in the arm's base frame. Commands outside it are
#: clipped and flagged (``info["command_clipped"]``). Angles are wrapped to (-pi, pi] first.
WORKSPACE_LOW: tuple[float, ...] = (0.10, -0.40, 0.00, -math.pi, -math.pi, -math.pi, 0.0)
WORKSPACE_HIGH: tuple[float, ...] = (0.60, 0.40, 0.45, math.pi, math.pi, math.pi, 0.088)

#: Bounds of the measured pose in observations (the arm cannot leave them). Measured
#: roll-pitch-yaw has pitch in [-pi/2, pi/2]; the gripper bounds leave room for the fingers
#: to be pushed past their end stops (MuJoCo's limits are soft: under violent random commands a
#: slide passes its stop by up to 15 mm, benchmarks/soak.py), 25 mm per finger.
POSE_OBS_LOW: tuple[float, ...] = (-1.0, -1.0, -1.0, -math.pi, -math.pi / 2, -math.pi, -0.05)
POSE_OBS_HIGH: tuple[float, ...] = (1.0, 1.0, 1.0, math.pi, math.pi / 2, math.pi, 0.138)
