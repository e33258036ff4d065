"""One ARX-R5 inside a compiled MuJoCo model: ids resolved once, servo settings applied once.

The env never looks a name up in its hot path: :class:`Arm` resolves every joint, actuator,
site, body and sensor of one arm at construction into ids and index arrays, which the env
turns into slices and the Rust stack's qpos layout once.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ec2c_gym import _core
from ec2c_gym.robot.checks import check_number
from ec2c_gym.robot.config import PHYSICS_DT_S, ControllerConfig
from ec2c_gym.robot.constants import (
    ARM_ACTUATORS,
    ARM_JOINTS,
    BASE_BODY,
    COMPENSATED_BODIES,
    FINGER_ACTUATORS,
    FINGER_JOINTS,
    PAYLOAD_BODY,
    PAYLOAD_GEOM,
    TCP_CONTACT_SENSOR,
    TCP_SITE,
    TOOL_CONTACT_SENSOR,
    WRIST_BODY,
)

#: Radius (m) of the solid sphere used for the payload's inertia.
_PAYLOAD_RADIUS_M = 0.02

#: Where MuJoCo's compiled ``dcmotor`` keeps its on-board controller's position and velocity
#: gains (kp, kd) in ``actuator_gainprm``: after resistance, motor constant and two reserved
#: slots (``tests/test_controller.py`` checks the layout against a compiled actuator).
DCMOTOR_KP, DCMOTOR_KD = 4, 6


def set_drive_envelope(
    model: mujoco.MjModel, actuators: np.ndarray, knee: float | None, lag: float | None
) -> None:
    """Rewrite the arm drives' velocity-envelope knee (rad/s) and torque lag (s) in ``model``
    (None: keep ``arx_r5.xml``'s): the resistance is knee / torque limit (motorconst 1,
    ``gainprm[0]``), the lag the dcmotor's electrical time constant (``dynprm[0]``). A study
    knob (``tools/joint_speeds.py`` and ``docs/results/archive/scripts/drive_envelope.py``
    sweep them). A knee or lag that is not a positive number raises ValueError (MuJoCo would
    abort on it)."""
    for name, value in (("knee", knee), ("lag", lag)):
        if value is not None and not check_number(name, value) > 0.0:
            raise ValueError(f"{name} must be positive, got {value}")
    if knee is not None:
        model.actuator_gainprm[actuators, 0] = knee / model.actuator_forcerange[actuators, 1]
    if lag is not None:
        model.actuator_dynprm[actuators, 0] = lag


class Arm:
    """Index arrays and kinematics of one arm; ``prefix`` selects it in a bimanual scene."""

    def __init__(self, model: mujoco.MjModel, prefix: str = "") -> None:
        def name(s: str) -> str:
            return prefix + s

        self.prefix = prefix
        joints = [model.joint(name(j)) for j in ARM_JOINTS]
        if any(np.any(j.pos != 0.0) for j in joints):
            raise ValueError("arm joints must sit at their body origins (joint pos = 0)")
        self.qpos_adr = np.array([j.qposadr[0] for j in joints])
        self.finger_qpos_adr = np.array([model.joint(name(j)).qposadr[0] for j in FINGER_JOINTS])
        self.arm_actuators = np.array([model.actuator(name(a)).id for a in ARM_ACTUATORS])
        self.finger_actuators = np.array([model.actuator(name(a)).id for a in FINGER_ACTUATORS])
        #: Actuator ids in control order: 6 joints, then 2 fingers.
        self.actuators = np.concatenate([self.arm_actuators, self.finger_actuators])
        self.tcp_site = model.site(name(TCP_SITE)).id
        self.base_body = model.body(name(BASE_BODY)).id
        self.wrist_body = model.body(name(WRIST_BODY)).id
        self.payload_body = model.body(name(PAYLOAD_BODY)).id
        self.payload_geom = model.geom(name(PAYLOAD_GEOM)).id
        self.compensated_bodies = np.array([model.body(name(b)).id for b in COMPENSATED_BODIES])
        sensors = [name(TCP_CONTACT_SENSOR)]
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name(TOOL_CONTACT_SENSOR)) >= 0:
            sensors.append(name(TOOL_CONTACT_SENSOR))
        #: sensordata addresses of the contact sensors summed into the TCP wrench.
        self.sensor_adrs = tuple(int(model.sensor(s).adr[0]) for s in sensors)
        self.kinematics = self._kinematics(model, joints)
        dcmotor = int(mujoco.mjtGain.mjGAIN_DCMOTOR)
        if np.any(model.actuator_gaintype[self.arm_actuators] != dcmotor):
            raise ValueError("the arm joints' actuators must be dcmotor servos (arx_r5.xml)")
        # Nominal gains, read once so that scaling never compounds.
        self.nominal_kp = model.actuator_gainprm[self.arm_actuators, DCMOTOR_KP].copy()
        self.nominal_kv = model.actuator_gainprm[self.arm_actuators, DCMOTOR_KD].copy()

    def _kinematics(self, model: mujoco.MjModel, joints: list) -> _core.ArmKinematics:
        bodies = [j.bodyid[0] for j in joints]
        return _core.ArmKinematics(
            np.ascontiguousarray(model.body_pos[bodies]),
            np.ascontiguousarray(model.body_quat[bodies]),
            np.ascontiguousarray(model.jnt_axis[[j.id for j in joints]]),
            model.site_pos[self.tcp_site].copy(),
            model.site_quat[self.tcp_site].copy(),
            np.array([j.range[0] for j in joints]),
            np.array([j.range[1] for j in joints]),
        )

    def apply_controller(self, model: mujoco.MjModel, cfg: ControllerConfig) -> None:
        """Write the servo settings into ``model`` (from nominal values, never compounding)."""
        model.actuator_gainprm[self.arm_actuators, DCMOTOR_KP] = self.nominal_kp * cfg.gain_scale
        model.actuator_gainprm[self.arm_actuators, DCMOTOR_KD] = self.nominal_kv * cfg.gain_scale
        model.body_gravcomp[self.compensated_bodies] = cfg.gravcomp_scale
        # Half a step short of the whole number of steps, so that floating-point rounding of
        # ``time - delay`` never selects the sample one step too old.
        steps = cfg.command_delay_steps
        model.actuator_delay[self.actuators] = (steps - 0.5) * PHYSICS_DT_S if steps else 0.0
        # The payload's mass is an episode setting (ec2c_gym.envs.scene.Scene.episode_masses).
        model.geom_rgba[self.payload_geom, 3] = 1.0 if cfg.payload_mass > 0 else 0.0

    @staticmethod
    def finger_targets(gripper_width: np.ndarray) -> np.ndarray:
        """The two finger slides' targets for a gripper width (..., 1): half the width each.

        The commanded half of the gripper-width rule; the measured width is the sum of the two
        slides (``rust/stack.rs`` ``gripper_width``, which the robot stack reads E's width by and
        the compiled task hooks judge a grasp by).
        """
        half = 0.5 * gripper_width
        return np.concatenate((half, half), axis=-1)

    def payload_nominal(self, model: mujoco.MjModel) -> tuple[float, np.ndarray]:
        """The payload's reference mass and inertia: a solid sphere of the payload's radius,
        so that scaling the inertia with the mass keeps it one."""
        mass = float(model.body_mass[self.payload_body])
        return mass, np.full(3, 0.4 * mass * _PAYLOAD_RADIUS_M**2)
