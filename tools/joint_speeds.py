"""Joint speeds under uniform-random actions, against the servo targets' rated speeds.

    python tools/joint_speeds.py [--env ID ...] [--steps 3000] [--seed 3] [--no-contacts]
                                   [--knee RAD_S] [--lag S]

For each id: ``--steps`` control ticks of actions drawn uniformly from the action space (reset
with the next seed whenever an episode ends), and per arm joint the largest speed of its
servo target (the rate-limited joint target sent to the position actuator, per tick) and the
99.5th percentile and maximum of the joint's own speed, read at every control tick, with the
ratios to the rated limit (``JOINT_VELOCITY_LIMITS_RAD_S``). ``--no-contacts`` disables contact
in the model. ``--knee`` and ``--lag`` override the drives' velocity-envelope knee (rad/s) and
torque lag (s) of ``arx_r5.xml`` (docs/robot.md: the two chosen values and their sweep).

The last rows split the ticks by cause. A joint is *overpowered* at a physics step when the
constraint forces (contacts and joint limits) press on it harder than its motor's torque limit:
then the speeds of its arm are set by the collision, not by the drives (no drive can hold a
joint against more than its peak torque, and the impulse reaches every joint of the arm through
the mass matrix). ``drive-limited`` rows are the same statistics over the ticks that are not
within ``OVERPOWERED_WINDOW_TICKS`` of such a step on the joint's arm; the count of excluded
ticks is printed per joint. Overpowered steps are found with MuJoCo's control callback
(``mjcb_control``, called once per physics step inside ``mj_step``), so the env's single
``mj_step(model, data, nstep)`` per tick stays as it is.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import mujoco
import numpy as np

import ec2c_gym
from ec2c_gym.robot.arm import set_drive_envelope
from ec2c_gym.robot.constants import JOINT_VELOCITY_LIMITS_RAD_S

#: Ticks after an overpowered step still counted as set by it: the motor's peak torque brakes
#: the wrist (the lightest joint) from 10x its rated speed within two ticks, and the window
#: leaves one more.
OVERPOWERED_WINDOW_TICKS = 3


class OverpowerProbe:
    """Per physics step, whether the constraint torque on each dof of ``dof`` exceeded
    ``limit`` (N m). ``qfrc_constraint`` read in the control callback is the previous step's
    solution, so :meth:`take`, called after the tick, adds the tick's last step from ``data``
    and returns the flags of the tick's steps (and of the previous tick's last one)."""

    def __init__(self, dof: np.ndarray, limit: np.ndarray) -> None:
        self.dof, self.limit = dof, limit
        self.flags = np.zeros(len(dof), dtype=bool)

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.record(data)

    def record(self, data: mujoco.MjData) -> None:
        self.flags |= np.abs(data.qfrc_constraint[self.dof]) > self.limit

    def take(self, data: mujoco.MjData) -> np.ndarray:
        self.record(data)
        flags, self.flags = self.flags, np.zeros_like(self.flags)
        return flags


def measure(
    env_id: str,
    steps: int,
    seed: int,
    contacts: bool,
    knee: float | None = None,
    lag: float | None = None,
) -> dict[str, np.ndarray]:
    env = gym.make(env_id)
    u = env.unwrapped
    if not contacts:
        u.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    set_drive_envelope(u.model, np.concatenate([arm.arm_actuators for arm in u.arms]), knee, lag)
    qpos_adr = np.array(u.scene.qpos_layout[0])
    dof = np.array(
        [u.model.jnt_dofadr[np.flatnonzero(u.model.jnt_qposadr == a)[0]] for a in qpos_adr]
    )
    ctrl = np.array([i for arm in u.arms for i in arm.actuators[:6]])
    probe = OverpowerProbe(dof, u.model.actuator_forcerange[ctrl, 1])
    env.action_space.seed(seed)
    env.reset(seed=seed)
    speeds, target_speeds, overpowered = [], [], []
    previous = u.data.ctrl[ctrl].copy()
    episode = 0
    mujoco.set_mjcb_control(probe)
    try:
        for _ in range(steps):
            probe.take(u.data)  # drops what a reset's forward passes flagged
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            overpowered.append(probe.take(u.data))
            target = u.data.ctrl[ctrl].copy()
            target_speeds.append(np.abs(target - previous) / u.control_dt)
            speeds.append(np.abs(u.data.qvel[dof]))
            previous = target
            if terminated or truncated:
                episode += 1
                env.reset(seed=seed + episode)
                previous = u.data.ctrl[ctrl].copy()
    finally:
        mujoco.set_mjcb_control(None)
    speeds_a, targets_a = np.array(speeds), np.array(target_speeds)
    # An impulse on one link reaches every joint of its arm through the mass matrix, so an
    # overpowered joint marks its whole arm.
    per_arm = np.array(overpowered).reshape(len(overpowered), -1, 6).any(axis=2)
    excluded = np.repeat(_windowed(per_arm, OVERPOWERED_WINDOW_TICKS), 6, axis=1)
    drive = np.where(excluded, np.nan, speeds_a)
    return {
        "target_max": targets_a.max(axis=0),
        "p995": np.percentile(speeds_a, 99.5, axis=0),
        "max": speeds_a.max(axis=0),
        "drive_p995": np.nanpercentile(drive, 99.5, axis=0),
        "drive_max": np.nanmax(drive, axis=0),
        "excluded": excluded.sum(axis=0),
        "over_6_5": np.array([(speeds_a > 6.5).any(axis=1).sum()]),
    }


def _windowed(flags: np.ndarray, window: int) -> np.ndarray:
    """``flags`` (ticks x joints) spread forward over ``window`` more ticks."""
    out = flags.copy()
    for k in range(1, window + 1):
        out[k:] |= flags[:-k]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", action="append", choices=sorted(ec2c_gym.REGISTRY))
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--no-contacts", action="store_true")
    parser.add_argument("--knee", type=float, help="velocity-envelope knee (rad/s)")
    parser.add_argument("--lag", type=float, help="drive torque lag (s)")
    args = parser.parse_args()
    if any(v is not None and v <= 0 for v in (args.knee, args.lag)):
        parser.error("--knee and --lag must be positive")
    for env_id in args.env or list(ec2c_gym.REGISTRY):
        r = measure(env_id, args.steps, args.seed, not args.no_contacts, args.knee, args.lag)
        n = len(r["max"])
        limits = np.tile(JOINT_VELOCITY_LIMITS_RAD_S, n // 6)
        drive = (
            "" if args.knee is None and args.lag is None else f", knee {args.knee}, lag {args.lag}"
        )
        contacts = not args.no_contacts
        print(f"{env_id} ({args.steps} steps, seed {args.seed}, contacts {contacts}{drive})")
        print("  joint               " + " ".join(f"{j % 6 + 1:>6d}" for j in range(n)))
        for key, label in (
            ("target_max", "target max"),
            ("p995", "speed p99.5"),
            ("max", "speed max"),
            ("drive_p995", "drive-limited p99.5"),
            ("drive_max", "drive-limited max"),
        ):
            print(f"  {label:19s} " + " ".join(f"{v:6.1f}" for v in r[key]))
            print(f"  {'  / rated':19s} " + " ".join(f"{v:6.2f}" for v in r[key] / limits))
        print("  ticks overpowered   " + " ".join(f"{int(v):6d}" for v in r["excluded"]))
        print(f"  ticks with a joint above 6.5 rad/s: {int(r['over_6_5'][0])}")


if __name__ == "__main__":
    main()
