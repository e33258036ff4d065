"""The camera model of the task state (``ec2c_gym.tasks.perception``, ``rust/tasks/perception.rs``):
per-camera calibration errors that move everything a camera sees together, per-entry jitter."""

from __future__ import annotations

import string
from typing import ClassVar

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from conftest import ENV_IDS

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym import _core
from ec2c_gym.envs.registry import CONVEYOR_SORT, PLUG_BLIND, PLUG_CLEAR, TOSS, WIPE
from ec2c_gym.tasks.base import arms_config
from ec2c_gym.tasks.perception import CAMERAS, KINDS, CameraModel, parse_view
from ec2c_gym.tasks.toss import TossEnv, TossTask
from ec2c_gym.tasks.wipe import TOP_Z


def _surface_z(u) -> float:
    """Wipe's ink centroid height on the body's top (the hooks' ``surface_z``)."""
    body = u.task.mw_body
    r = u.data.xmat[body].reshape(3, 3)
    return float(u.data.xpos[body][2] + r[2] @ np.array([*u.record.centroid, TOP_Z]))


def expected_estimate(u, true: np.ndarray, jitter: np.ndarray, calibration: np.ndarray):
    """The task state the model specifies, computed here from the cameras' poses."""
    view, out, at = u.task.view, true.copy(), 0
    while at < len(view.kinds):
        kind, slot = view.kinds[at], view.slots[at]
        size = KINDS[kind][0]
        cam = u.model.cam(view.cameras[slot]).id
        r, o = u.data.cam_xmat[cam].reshape(3, 3), u.data.cam_xpos[cam]
        omega, shift = r @ calibration[slot, :3], r @ calibration[slot, 3:]
        x = out[at : at + size]
        if kind in "psh":
            p = np.array([*x[:2], x[2] if kind != "s" else _surface_z(u)])
            x += (shift + np.cross(omega, p - o))[:size]
        elif kind == "q":
            turn, angle = np.empty(4), np.linalg.norm(omega)
            axis = omega / angle if angle > 0 else np.array([1.0, 0.0, 0.0])
            mujoco.mju_axisAngle2Quat(turn, axis, angle)
            mujoco.mju_mulQuat(x, turn, x.copy())
        elif kind == "v":
            x += np.cross(omega, x)
        elif kind == "z":
            x += omega[2]
        if kind != "x":
            x += jitter[at : at + size]
        at += size
    return out


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_task_state_is_the_specified_estimate_and_exact_on_request(env_id):
    env = gym.make(env_id)
    exact = gym.make(env_id, perception="exact")
    u, ue = env.unwrapped, exact.unwrapped
    obs, info = env.reset(seed=5)
    obs_e, _ = exact.reset(seed=5)
    for t in range(4):
        state = u.get_state()
        true = u.task.task_state(u.data, u.record)
        want = expected_estimate(u, true, state.noise[t], state.calibration)
        np.testing.assert_allclose(obs["task_state"], want, rtol=0, atol=1e-12)
        assert np.array_equal(obs_e["task_state"], ue.task.task_state(ue.data, ue.record))
        assert env.observation_space.contains(obs) and exact.observation_space.contains(obs_e)
        obs, _, _, _, info = env.step(info["command"])
        obs_e, *_ = exact.step(info["command"])
    # Exact: the same draws are made (the generator's stream is the same), then zeroed.
    assert not ue.get_state().calibration.any() and not ue.get_state().noise.any()
    assert u.get_state().calibration.any()
    assert u.get_state().rng_state == ue.get_state().rng_state


def test_the_jitter_and_the_calibration_follow_the_camera_models():
    env = gym.make(CONVEYOR_SORT)
    u = env.unwrapped
    assert u.task.view.cameras == ("head",)
    tables, errors = [], []
    for seed in range(200):
        env.reset(seed=seed)
        state = u.get_state()
        tables.append(state.noise)
        errors.append(state.calibration[0])
    # The jitter: white per frame, the std of its camera and kind; none on the exact bins.
    spread = tables[0].std(axis=0)
    np.testing.assert_allclose(spread, u.task.noise_std, rtol=0.1, atol=0.0)
    head = CAMERAS["head"]
    assert u.task.noise_std[0] == head.position_m and u.task.noise_std[7] == head.velocity_m_s
    assert not u.task.noise_std[10:16].any() and u.task.noise_std[16] == head.position_m
    # The calibration: rotation then translation, per camera axis.
    np.testing.assert_allclose(np.std(errors, axis=0), u.task.calibration_std[0], rtol=0.2)
    with pytest.raises(ValueError, match="perception"):
        gym.make(CONVEYOR_SORT, perception="blurry")


def _plug_near_hole(env, seed: int, above: float = 0.015) -> tuple[np.ndarray, np.ndarray]:
    """The estimated and true task state one tick after the plug is put above the hole."""
    u = env.unwrapped
    _, info = env.reset(seed=seed)
    q = u.task.plug_qpos
    u.data.qpos[q.start : q.start + 3] = u.task.hole_centre(u.record) + np.array([0, 0, above])
    u.data.qvel[:] = 0.0
    mujoco.mj_forward(u.model, u.data)
    obs, *_ = env.step(info["command"])
    return obs["task_state"], u.task.task_state(u.data, u.record)


def test_plug_and_hole_seen_together_are_as_accurate_as_the_jitter():
    """The wrist camera's calibration moves the plug and the hole together: their relative
    error is the jitter of two entries (sqrt(2) * 0.3 mm), far below the absolute error."""
    env = gym.make(PLUG_CLEAR)
    absolute, relative = [], []
    for seed in range(50):
        est, true = _plug_near_hole(env, seed)
        absolute.append(est[:3] - true[:3])
        relative.append((est[:3] - est[7:10]) - (true[:3] - true[7:10]))
    jitter = CAMERAS["wrist"].position_m * np.sqrt(2)
    rel_std, abs_std = np.std(relative, axis=0), np.std(absolute, axis=0)
    assert np.all(rel_std < 1.5 * jitter) and np.all(rel_std > 0.6 * jitter), rel_std
    # The absolute error's std: the 1 mm translation, the 0.3 degree rotation across the
    # camera's 5-10 cm to the plug and the jitter, about 1.15 mm, 2.7 times the relative one;
    # 50 seeds estimate each std to about 10 %.
    assert np.all(abs_std > 2.0 * rel_std), (abs_std, rel_std)


def test_one_cameras_error_is_shared_by_what_it_sees():
    """Wipe's body and its ink centroid, both seen by the head camera, carry nearly the same
    error: the rotation error times their separation and the jitter tell them apart."""
    env = gym.make(WIPE)
    body, ink = [], []
    for seed in range(40):
        obs, _ = env.reset(seed=seed)
        u = env.unwrapped
        true = u.task.task_state(u.data, u.record)
        body.append(obs["task_state"][:2] - true[:2])
        ink.append(obs["task_state"][7:9] - true[7:9])
    body_e, ink_e = np.array(body), np.array(ink)
    for axis in range(2):
        assert np.corrcoef(body_e[:, axis], ink_e[:, axis])[0, 1] > 0.9
    assert np.all(np.std(body_e - ink_e, axis=0) < 0.4 * np.std(body_e, axis=0))


class TwoCameraToss(TossTask):
    """Toss with its bin declared as the wrist camera's (a test of two cameras' errors)."""

    state_kinds: ClassVar[str] = "head:pppqqqqvvv wrist:ppp head:hhh"


def test_cameras_and_episodes_have_independent_errors():
    env = TossEnv(task=TwoCameraToss())
    assert env.task.view.cameras == ("head", "wrist")
    assert env.task.view.slots == (0,) * 10 + (1,) * 3 + (0,) * 3
    draws, cube, bin_ = [], [], []
    env.reset(seed=0)
    for _ in range(300):  # episodes of one generator, one after the other
        obs, _ = env.reset()
        draws.append(env.get_state().calibration)
        true = env.task.task_state(env.data, env.record)
        cube.append(obs["task_state"][0] - true[0])
        bin_.append(obs["task_state"][10] - true[10])
    draws = np.array(draws)
    np.testing.assert_allclose(draws.std(axis=0), env.task.calibration_std, rtol=0.2)
    unit = (draws / env.task.calibration_std).reshape(len(draws), 12)
    corr = np.corrcoef(unit.T)
    assert np.abs(corr[:6, 6:]).max() < 0.25  # head against wrist
    lag = np.corrcoef(unit[:-1].ravel(), unit[1:].ravel())[0, 1]
    assert abs(lag) < 0.1  # one episode against the next
    assert abs(np.corrcoef(cube, bin_)[0, 1]) < 0.25


def test_set_state_restores_the_episodes_camera_errors():
    env = gym.make(PLUG_BLIND)
    u = env.unwrapped
    _, info = env.reset(seed=1)
    saved = u.get_state()
    after = [env.step(info["command"])[0]["task_state"] for _ in range(3)]
    env.reset(seed=2)
    assert not np.array_equal(u.get_state().calibration, saved.calibration)
    u.set_state(saved)
    again = [env.step(info["command"])[0]["task_state"] for _ in range(3)]
    assert all(np.array_equal(a, b) for a, b in zip(after, again, strict=True))
    bad = u.get_state()
    bad.calibration = np.zeros((2, 6))
    with pytest.raises(ValueError, match="another task"):
        u.set_state(bad)


def test_plug_blind_keeps_its_occlusion_error_on_top_of_the_camera():
    """Within 2 cm of the faceplate the blind hole estimate is off by PlugBlind's 2-4 mm error
    plus the wrist camera's: the same tick without camera errors isolates the occlusion."""
    env = gym.make(PLUG_BLIND)
    exact = gym.make(PLUG_BLIND, perception="exact")
    for seed in range(3):
        est, _ = _plug_near_hole(env, seed, above=0.03)
        est_e, _ = _plug_near_hole(exact, seed, above=0.03)
        record = env.unwrapped.record
        hole = env.unwrapped.task.hole_centre(record)
        np.testing.assert_allclose(est_e[7:10] - hole, record.blind_error, rtol=0, atol=1e-15)
        assert 0.002 <= np.linalg.norm(record.blind_error) <= 0.004
        camera = (est[7:10] - est[:3]) - (est_e[7:10] - est_e[:3])
        assert np.linalg.norm(camera) < 0.002  # the camera's relative error, near the jitter


def test_bad_camera_models_and_declarations_are_rejected_naming_the_problem():
    good = CAMERAS["head"]
    values = {f: getattr(good, f) for f in good.__dataclass_fields__}
    with pytest.raises(ValueError, match="rotation_rad"):
        CameraModel(**{**values, "rotation_rad": -0.1})
    with pytest.raises(ValueError, match="position_m"):
        CameraModel(**{**values, "position_m": float("nan")})
    with pytest.raises(TypeError, match="quaternion"):
        CameraModel(**{**values, "quaternion": "small"})
    with pytest.raises(TypeError, match="state_kinds"):
        parse_view(("head", "ppp"), 3)
    with pytest.raises(ValueError, match="groups of 4"):
        parse_view("head:qqq", 3)
    with pytest.raises(ValueError, match="'w' in"):
        parse_view("wrist:pppw", 4)
    with pytest.raises(ValueError, match="hand groups"):
        parse_view("head:hhhppp", 6)
    with pytest.raises(ValueError, match="camera:letters"):
        parse_view("pppqqqq", 7)
    with pytest.raises(ValueError, match="'eye'"):
        parse_view("eye:ppp", 3)
    with pytest.raises(ValueError, match="declares 3 entries, the task state has 4"):
        parse_view("head:ppp", 4)
    assert parse_view("left/wrist:ppp head:z", 4).cameras == ("left/wrist", "head")

    class NoSuchCamera(TossTask):
        state_kinds: ClassVar[str] = "left/head:pppqqqqvvvppphhh"

    with pytest.raises(ValueError, match="'left/head' is not in the model"):
        TossEnv(task=NoSuchCamera())


def test_the_compiled_hooks_take_the_kinds_of_the_python_table():
    """KINDS is the one table of the kinds in Python; the compiled view
    (``rust/tasks/perception.rs``) has its own. Asked through ConveyorSort's hooks (16 entries
    of their own, then one hand group), the compiled view takes exactly KINDS' letters, each in
    whole groups of KINDS' size."""
    u = gym.make(CONVEYOR_SORT).unwrapped
    task = u.task
    own = len(task.view.kinds) - task.view.kinds.count("h")
    base = {**arms_config(u.arms), **task.view.hooks_config(u.model), **task.hooks_config()}

    def taken(kinds: str) -> bool:
        config = {**base, "view_kinds": [ord(k) for k in kinds], "view_slots": [0] * len(kinds)}
        try:
            _core.TaskHooks(task.kind, config)
        except _core.CoreError:
            return False
        return True

    def runs(kind: str) -> set[int]:  # the run lengths up to 4 the view takes, where it goes
        if kind == "h":  # after the hooks' own entries
            return {m for m in range(1, 5) if taken("x" * own + "h" * m)}
        return {m for m in range(1, 5) if taken(kind * m + "x" * (own - m) + "hhh")}

    assert {c for c in string.printable if runs(c) or taken("x" * own + c * 3)} == set(KINDS)
    for kind, (size, _) in KINDS.items():
        assert runs(kind) == {m for m in range(1, 5) if m % size == 0}, kind


def test_every_camera_ends_with_the_grippers_it_sees():
    for env_id in ENV_IDS:
        task = gym.make(env_id).unwrapped.task
        arms = len(task.arm_prefixes)
        hands = task.view.hands
        assert [arm for _, _, arm in hands] == list(range(arms)) * len(task.view.cameras)
        assert hands[-1][0] + 3 == task.task_state_dim
        assert task.view.kinds.endswith("h" * 3 * arms)


def test_each_point_is_moved_by_the_error_of_the_hand_seen_nearest_it():
    view = parse_view("head:pppssxhhhhhh", 12)
    assert view.hands == ((6, 0, 0), (9, 0, 1))
    tcp = np.array([[0.3, 0.2, 0.1], [0.3, -0.2, 0.1]])
    left_error, right_error = np.array([0.004, 0.0, 0.001]), np.array([-0.002, 0.003, 0.0])
    state = np.array(
        [0.32, -0.18, 0.05, 0.29, 0.21, 7.0, *(tcp[0] + left_error), *(tcp[1] + right_error)]
    )
    out = view.relative_to_hands(state, tcp)
    np.testing.assert_allclose(out[:3], state[:3] - right_error, atol=1e-15)
    np.testing.assert_allclose(out[3:5], state[3:5] - left_error[:2], atol=1e-15)
    np.testing.assert_array_equal(out[5:], state[5:])  # the exact entry and the hands stay
    alone = parse_view("head:ppp", 3)
    np.testing.assert_array_equal(alone.relative_to_hands(state[:3], tcp), state[:3])


def test_the_hand_seen_beside_an_object_cancels_the_cameras_calibration():
    """Toss's cube held 3 cm under the TCP: the head camera's estimate is off by its
    calibration (about 10 mm); perceived against the seen gripper, by the jitter of the two
    and the rotation error across 3 cm."""
    env = gym.make(TOSS)
    u = env.unwrapped
    raw, seen = [], []
    for seed in range(20):
        _, info = env.reset(seed=seed)
        q = u.task.cube_qpos
        u.data.qpos[q.start : q.start + 3] = u.data.site_xpos[u.arms[0].tcp_site] - [0, 0, 0.03]
        u.data.qvel[:] = 0.0
        mujoco.mj_forward(u.model, u.data)
        obs, *_ = env.step(info["command"])
        true = u.task.task_state(u.data, u.record)[:3]
        raw.append(np.linalg.norm(obs["task_state"][:3] - true))
        seen.append(np.linalg.norm(u.task.perceived(obs)[:3] - true))
    assert np.mean(raw) > 0.006
    assert np.mean(seen) < 0.35 * np.mean(raw)
