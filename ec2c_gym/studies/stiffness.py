"""Effective Cartesian stiffness of the arm under quasi-static rigid contact (paper, Table 2).

The rig is the bare arm scene plus a small probe sphere centred on the TCP and an immovable
(mocap) wall just touching it, with enough friction that the probe sticks (as a probe pressed on
a scale does). The wall collides with the probe only, so the fingers around the TCP never touch
it, and the contact point lies 3 mm from the TCP, so the contact puts almost no moment on it.
The command is stepped into the wall; after each step the arm settles and the force on the wall
and the command-execution mismatch along the push direction are recorded. ``k`` is the slope
of a least-squares line of force against mismatch, ``R^2`` its coefficient of determination.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import mujoco
import numpy as np

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.robot.constants import TCP_SITE, WRIST_BODY
from ec2c_gym.tasks.base import Task, TaskRecord

#: The paper's two test configurations (joint angles, rad) and Table 2.
POSES: dict[str, tuple[float, ...]] = {
    "contracted": (0.0, 1.02, 0.70, 1.03, 0.0, 0.0),
    "extended": (0.0, 1.82, 1.74, -0.27, 0.0, 0.0),
}
AXES: dict[str, np.ndarray] = {
    "X": np.array([1.0, 0.0, 0.0]),
    "Y": np.array([0.0, 1.0, 0.0]),
    "Z": np.array([0.0, 0.0, -1.0]),
}
#: Paper, Table 2: (k N/m, R^2) per axis and pose.
PAPER_TABLE2: dict[tuple[str, str], tuple[float, float]] = {
    ("X", "contracted"): (3501.0, 0.981),
    ("X", "extended"): (2914.0, 0.977),
    ("Y", "contracted"): (791.0, 0.998),
    ("Y", "extended"): (314.0, 0.995),
    ("Z", "contracted"): (1709.0, 0.977),
    ("Z", "extended"): (328.0, 0.992),
}
_PROBE_RADIUS_M = 0.003
#: Collision bit shared by the probe and the wall only.
_PROBE_BIT = 4


@dataclass(frozen=True)
class StiffnessResult:
    """One axis in one pose: samples, fitted slope (N/m), intercept (N) and R^2."""

    axis: str
    pose: str
    mismatch_m: np.ndarray
    force_n: np.ndarray
    k_n_per_m: float
    intercept_n: float
    r2: float


class StiffnessTask(Task):
    """The bare arm with a probe and a wall (not a task to solve; the characterisation's rig)."""

    kind: ClassVar[str] = "fixture"
    xml_file: ClassVar[str] = "arx_r5/scene.xml"
    state_kinds: ClassVar[str] = ""
    episode_s: ClassVar[float] = 60.0
    terminate_on_success: ClassVar[bool] = False
    stage_names: ClassVar[tuple[str, ...]] = ()
    reward_weights: ClassVar[dict[str, float]] = {"success": 0.0}

    def __init__(self, pose: str, axis: str) -> None:
        if pose not in POSES:
            raise ValueError(f"pose must be one of {sorted(POSES)}, got {pose!r}")
        if axis not in AXES:
            raise ValueError(f"axis must be one of {sorted(AXES)}, got {axis!r}")
        self.pose, self.axis = pose, axis

    def load_model(self) -> mujoco.MjModel:
        spec = mujoco.MjSpec.from_file(str(self.model_path()))
        u = AXES[self.axis]
        spec.body(WRIST_BODY).add_geom(
            name="probe",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[_PROBE_RADIUS_M, 0, 0],
            pos=spec.site(TCP_SITE).pos,
            contype=_PROBE_BIT,
            conaffinity=0,
            condim=3,
            friction=[2.0, 0.0, 0.0],
            density=0,
            solref=[0.004, 1],
            rgba=[0.9, 0.6, 0.1, 1],
        )
        wall = spec.worldbody.add_body(name="wall", mocap=True, pos=[0.0, 0.0, -1.0])
        size = np.full(3, 0.03)
        size[np.argmax(np.abs(u))] = 0.01
        wall.add_geom(
            name="wall",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=size,
            contype=0,
            conaffinity=_PROBE_BIT,
            condim=3,
            friction=[2.0, 0.0, 0.0],
            solref=[0.004, 1],
            rgba=[0.4, 0.4, 0.8, 0.6],
        )
        model = spec.compile()
        # Start in the test pose, gripper closed.
        k = model.key("home").id
        model.key_qpos[k, :6] = POSES[self.pose]
        model.key_ctrl[k, :6] = POSES[self.pose]
        model.key_qpos[k, 6:8] = 0.0
        model.key_ctrl[k, 6:8] = 0.0
        return model

    def resolve(self, model: mujoco.MjModel, arms: list) -> None:
        self.wall_mocap = int(model.body("wall").mocapid[0])
        self.probe = int(model.geom("probe").id)

    def reset(self, data, rng: np.random.Generator, options: dict) -> TaskRecord:
        data.mocap_pos[self.wall_mocap] = (0.0, 0.0, -1.0)
        return self.new_record()


class StiffnessRig(EC2CEnv):
    """The characterisation's env: :class:`StiffnessTask` in one pose, pushing along one axis."""

    task_class: ClassVar[type[Task]] = StiffnessTask
    task: StiffnessTask

    def __init__(self, pose: str, axis: str, **kwargs) -> None:
        super().__init__(StiffnessTask(pose, axis), task_state=False, **kwargs)

    def place_wall(self) -> None:
        """Put the wall's face on the probe's current surface along the push direction."""
        u = AXES[self.task.axis]
        probe = self.data.geom_xpos[self.task.probe]
        self.data.mocap_pos[self.task.wall_mocap] = probe + (_PROBE_RADIUS_M + 0.01) * u


def measure_stiffness(
    pose: str,
    axis: str,
    *,
    max_force_n: float = 20.0,
    n_points: int = 10,
    settle_s: float = 0.6,
    **env_kwargs,
) -> StiffnessResult:
    """Step the command into the wall and fit force against mismatch along the push axis."""
    env = StiffnessRig(pose, axis, **env_kwargs)
    u = AXES[axis]
    _, info = env.reset(seed=0)
    command = info["command"].copy()
    settle = max(1, round(settle_s / env.control_dt))
    for _ in range(settle * 2):
        _, _, _, _, info = env.step(command)
    env.place_wall()
    paper_k = PAPER_TABLE2[(axis, pose)][0]
    depth = max_force_n / paper_k  # command travel that reaches about max_force_n
    mismatch, force = [], []
    for s in np.linspace(0.0, depth, n_points + 1)[1:]:
        target = command.copy()
        target[:3] += s * u
        samples = []
        for i in range(settle):
            _, _, _, _, info = env.step(target)
            if info["physics_unstable"]:
                raise RuntimeError(f"physics unstable while probing {axis} in {pose} pose")
            if i >= settle - 10:
                samples.append((info["mismatch"][:3] @ u, -info["tcp_wrench"][:3] @ u))
        mm, f = np.mean(samples, axis=0)
        mismatch.append(mm)
        force.append(f)
    env.close()
    x, y = np.array(mismatch), np.array(force)
    k, b = np.polyfit(x, y, 1)
    r2 = 1.0 - np.sum((y - (k * x + b)) ** 2) / np.sum((y - y.mean()) ** 2)
    return StiffnessResult(axis, pose, x, y, float(k), float(b), float(r2))
