"""The servo stack behaves like the paper's arm: lag, sag, delay, stiffness (Table 2)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from ec2c_gym.envs.registry import PLUG_CLEAR
from ec2c_gym.studies.stiffness import AXES, PAPER_TABLE2, POSES, measure_stiffness


def _settle(env, command, seconds):
    info = None
    for _ in range(round(seconds / env.unwrapped.control_dt)):
        _, _, _, _, info = env.step(command)
    return info


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_free_space_step_reaches_90_percent_in_50_to_300_ms(axis):
    env = gym.make(PLUG_CLEAR)
    _, info = env.reset(seed=0)
    command = info["command"].copy()
    start = _settle(env, command, 1.0)["execution"][axis]
    target = command.copy()
    target[axis] += 0.05
    dt = env.unwrapped.control_dt
    rise = None
    for t in range(60):
        _, _, _, _, info = env.step(target)
        if rise is None and (info["execution"][axis] - start) >= 0.9 * 0.05:
            rise = (t + 1) * dt
    assert rise is not None, "the arm never reached 90 % of a 5 cm step within 1 s"
    assert 0.05 <= rise <= 0.3


def test_gravity_sag_grows_with_an_unmodelled_payload():
    sags = []
    for payload in (0.0, 0.5):
        env = gym.make(PLUG_CLEAR, payload_mass=payload)
        _, info = env.reset(seed=0)
        info = _settle(env, info["command"].copy(), 2.0)
        sags.append(info["mismatch"][2])  # command above execution: positive z mismatch
    assert sags[0] > 0
    assert sags[1] > sags[0] + 0.002  # 500 g: more than 2 mm extra sag


def test_lower_gravity_compensation_sags_more_and_higher_gain_less():
    def sag(**kw):
        env = gym.make(PLUG_CLEAR, **kw)
        _, info = env.reset(seed=0)
        return _settle(env, info["command"].copy(), 2.0)["mismatch"][2]

    nominal = sag()
    assert sag(gravcomp_scale=0.7) > nominal * 2
    assert sag(gain_scale=2.0) < nominal * 0.7


@pytest.mark.parametrize("delay", [0.0, 0.05, 0.1])
def test_command_delay_of_d_seconds_shifts_the_servo_input_by_exactly_d(delay):
    env = gym.make(PLUG_CLEAR, command_delay=delay)
    u = env.unwrapped
    _, info = env.reset(seed=0)
    command = info["command"].copy()
    _settle(env, command, 0.2)
    m, d = u.model, u.data
    act = int(u.arms[0].arm_actuators[1])
    before = d.ctrl[act]
    target = command.copy()
    target[0] += 0.03
    t_sent = d.time
    env.step(target)  # the new joint target enters ctrl at t_sent
    after = d.ctrl[act]
    assert after != before
    dt = m.opt.timestep

    def servo_input(t):
        # What the actuator reads at simulation time t (the buffer the dynamics read).
        return float(np.ravel(mujoco.mj_readCtrl(m, d, act, t, np.zeros(1), 0))[0])

    if delay == 0.0:
        assert m.actuator_delay[act] == 0.0
        return
    # The servo still sees the old target one physics step before t_sent + d, the new one at it.
    assert servo_input(t_sent + delay - dt) == pytest.approx(before)
    assert servo_input(t_sent + delay) == pytest.approx(after)


def test_command_delay_delays_the_motion():
    def first_motion(delay):
        env = gym.make(PLUG_CLEAR, command_delay=delay)
        _, info = env.reset(seed=0)
        command = info["command"].copy()
        start = _settle(env, command, 0.5)["execution"][1]
        target = command.copy()
        target[1] += 0.05
        for t in range(60):
            _, _, _, _, info = env.step(target)
            if info["execution"][1] - start > 0.001:
                return t
        return None

    assert first_motion(0.1) - first_motion(0.0) == pytest.approx(6, abs=1)  # 0.1 s = 6 ticks


def test_masses_are_set_from_nominal_never_compounded():
    kwargs = {"payload_mass": 0.5, "plug_mass": 0.08}
    a = gym.make(PLUG_CLEAR, **kwargs, contact_variation=0).unwrapped
    b = gym.make(PLUG_CLEAR, **kwargs, contact_variation=0).unwrapped
    for env in (a, b):
        for seed in range(3):
            env.reset(seed=seed)
    assert a.model.body("payload").mass[0] == pytest.approx(0.5)
    assert a.model.body("plug").mass[0] == pytest.approx(0.08)
    np.testing.assert_array_equal(a.model.body_mass, b.model.body_mass)
    c = gym.make(PLUG_CLEAR, contact_variation=0).unwrapped
    assert c.model.body("plug").mass[0] == pytest.approx(0.04)
    # The hidden variation scales the configured mass, from it each episode.
    varied = gym.make(PLUG_CLEAR, **kwargs).unwrapped
    for seed in (0, 1, 0):
        varied.reset(seed=seed)
        x = varied.hidden_params["plug_mass"]
        assert x != 0.0
        assert varied.model.body("plug").mass[0] == pytest.approx(0.08 * (1 + x))


@pytest.fixture(scope="module")
def stiffness():
    return {(a, p): measure_stiffness(p, a, contact_variation=0) for a in AXES for p in POSES}


@pytest.mark.parametrize("axis", list(AXES))
def test_force_is_linear_in_mismatch_and_near_table_2(stiffness, axis):
    for pose in POSES:
        r = stiffness[(axis, pose)]
        paper_k = PAPER_TABLE2[(axis, pose)][0]
        assert r.r2 > 0.95
        assert abs(r.k_n_per_m / paper_k - 1) < 0.35, (axis, pose, r.k_n_per_m, paper_k)
        assert r.force_n.max() > 5.0  # a real contact force was reached
    # The extended pose is softer on every axis, as in the paper.
    assert stiffness[(axis, "extended")].k_n_per_m < stiffness[(axis, "contracted")].k_n_per_m


def _joint_speed_rows(*extra: str) -> dict[str, list[list[float]]]:
    script = Path(__file__).parents[1] / "tools" / "joint_speeds.py"
    args = [sys.executable, str(script), "--env", PLUG_CLEAR, "--steps", "240", *extra]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows: dict[str, list[list[float]]] = {}
    for line in proc.stdout.splitlines()[2:]:
        label, *values = line.rsplit(maxsplit=6)
        if len(values) == 6 and not label.strip().startswith("ticks with"):
            rows.setdefault(label.strip(), []).append([float(v) for v in values])
    return rows


def test_random_actions_keep_the_joints_near_their_rated_speeds():
    """tools/joint_speeds.py, short, contacts off: the servo targets move at most at the rated
    speeds (the stack's rate limit) and the joints themselves, held by their reflected rotor
    inertia and the drives' velocity envelope, stay within 1.2x of them (before the envelope,
    the base joint reached 3.5x)."""
    rows = _joint_speed_rows("--no-contacts")
    target_ratio, speed_ratio = rows["/ rated"][0], rows["/ rated"][2]
    assert max(target_ratio) <= 1.01 and min(rows["target max"][0]) > 0.0
    assert max(speed_ratio) <= 1.2, speed_ratio
    assert min(rows["speed max"][0]) > 0.5  # every joint moved


def test_with_contacts_only_collisions_drive_a_joint_past_its_rated_speed():
    """tools/joint_speeds.py, contacts on: random commands bury the hand in the table, and the
    wrist is driven far past its rating; every such tick lies within the window after a step
    where a contact pressed a joint of the arm beyond its motor's torque limit, so the ticks
    outside those windows (the drive-limited rows) stay within 1.3x."""
    rows = _joint_speed_rows("--steps", "1200")
    raw_max, drive_p995, drive_max = rows["/ rated"][2], rows["/ rated"][3], rows["/ rated"][4]
    assert max(raw_max) > 1.5, raw_max  # collisions did happen
    assert max(drive_p995) <= 1.2 and max(drive_max) <= 1.3, (drive_p995, drive_max)
    excluded = rows["ticks overpowered"][0]
    assert 0 < excluded[0] < 1200 * 0.6, excluded


@pytest.mark.parametrize("joint", [0, 4])
def test_the_drive_envelope_holds_a_joint_at_its_velocity_limit(joint):
    """A joint target jumped far away (straight into ``ctrl``, past the stack's rate limit):
    the drive runs the joint at its velocity limit, within 5 %; with the envelope's clamp
    lifted (Vmax 1000 rad/s) the same jump drives it past 1.5x."""
    from ec2c_gym.robot.constants import JOINT_VELOCITY_LIMITS_RAD_S

    def peak(vmax: float | None) -> float:
        env = gym.make(PLUG_CLEAR)
        u = env.unwrapped
        env.reset(seed=0)
        u.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        act = u.arms[0].arm_actuators[joint]
        if vmax is not None:
            u.model.actuator_gainprm[act, 7] = vmax
        dof = u.model.jnt_dofadr[u.model.actuator_trnid[act, 0]]
        u.data.ctrl[act] += 1.0 if u.data.ctrl[act] < 0 else -1.0
        speeds = []
        for _ in range(240):
            mujoco.mj_step(u.model, u.data)
            speeds.append(abs(u.data.qvel[dof]))
        return max(speeds) / JOINT_VELOCITY_LIMITS_RAD_S[joint]

    assert 0.9 < peak(None) <= 1.05
    assert peak(1000.0) > 1.5


@pytest.mark.parametrize("knee, lag", [(0.0, None), (None, -0.001), (float("nan"), None)])
def test_a_drive_envelope_that_is_not_positive_is_refused(knee, lag):
    from ec2c_gym.robot.arm import set_drive_envelope

    env = gym.make(PLUG_CLEAR)
    u = env.unwrapped
    before = u.model.actuator_gainprm.copy()
    with pytest.raises(ValueError, match=r"knee|lag"):
        set_drive_envelope(u.model, u.arms[0].arm_actuators, knee, lag)
    assert np.array_equal(u.model.actuator_gainprm, before)


def test_the_arm_drives_are_dcmotors_with_the_gain_layout_the_arm_writes():
    """``Arm`` scales kp and kd in a dcmotor's ``gainprm`` at DCMOTOR_KP/KD: the layout of the
    MuJoCo build at hand (a compiled actuator with known gains), and the drives of arx_r5.xml
    carry the rated speeds as their velocity limits."""
    from ec2c_gym.robot.arm import DCMOTOR_KD, DCMOTOR_KP
    from ec2c_gym.robot.constants import JOINT_VELOCITY_LIMITS_RAD_S, MJCF_DIR

    probe = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="j"/><geom size="0.1" mass="1"/></body>'
        '</worldbody><actuator><dcmotor joint="j" input="pos" motorconst="1" resistance="0.1"'
        ' controller="7 0 3 0 0 5"/></actuator></mujoco>'
    )
    assert probe.actuator_gainprm[0, DCMOTOR_KP] == 7.0
    assert probe.actuator_gainprm[0, DCMOTOR_KD] == 3.0
    model = mujoco.MjModel.from_xml_path(str(MJCF_DIR / "arx_r5" / "arx_r5.xml"))
    np.testing.assert_allclose(model.actuator_gainprm[:6, 7], JOINT_VELOCITY_LIMITS_RAD_S)
    np.testing.assert_allclose(model.dof_armature[:6], [0.032] * 3 + [0.0018] * 3)


def test_servo_figures_are_nominal_by_default_and_ranges_under_variation():
    """tools/characterize_servo.py (docs/robot.md): one figure per line at the nominal servo,
    a range over the seeds where each episode draws its servo gain and gravity compensation, and
    the drawn gains spread the gravity sag by more than a millimetre."""
    script = [sys.executable, str(Path(__file__).parents[1] / "tools" / "characterize_servo.py")]
    nominal = subprocess.run(script, capture_output=True, text=True, check=True).stdout
    varied = subprocess.run(
        [*script, "--contact-variation", "1", "--seeds", "4"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert ".." not in nominal and "5 cm step X: 90 % in 133 ms" in nominal
    sag = re.search(r"sag at home: ([\d.]+)\.\.([\d.]+) mm", varied)
    assert sag is not None, varied
    assert float(sag.group(2)) - float(sag.group(1)) > 1.0
