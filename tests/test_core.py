"""The Rust core seen from Python: FK against MuJoCo, IK accuracy, errors."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import ec2c_gym  # noqa: F401  (registers the envs)
from ec2c_gym import _core
from ec2c_gym.envs.registry import PLUG_CLEAR


@pytest.fixture(scope="module")
def arm_env():
    env = gym.make(PLUG_CLEAR)
    yield env.unwrapped
    env.close()


def _random_q(rng, kin, n, margin=0.05):
    lo, hi = kin.q_lower + margin, kin.q_upper - margin
    return rng.uniform(lo, hi, size=(n, 6))


def test_fk_matches_mujoco_tcp_site(arm_env):
    m, arm = arm_env.model, arm_env.arms[0]
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for q in _random_q(rng, arm.kinematics, 300, margin=0.0):
        d.qpos[arm.qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        pose = arm.kinematics.fk(q)
        np.testing.assert_allclose(pose[:3], d.site_xpos[arm.tcp_site], atol=1e-6, rtol=0)
        rot = arm.kinematics.fk_matrix(q)[:3, :3]
        site_rot = d.site_xmat[arm.tcp_site].reshape(3, 3)
        # Angle of the relative rotation, which is what 1e-6 rad means.
        cos = np.clip((np.trace(rot.T @ site_rot) - 1) / 2, -1, 1)
        assert np.arccos(cos) < 1e-6


def test_default_chain_is_the_shipped_robot(arm_env):
    q = np.array([0.3, 1.2, 0.9, -0.4, 0.2, 0.1])
    np.testing.assert_allclose(
        _core.ArmKinematics.arx_r5().fk(q), arm_env.arms[0].kinematics.fk(q), atol=2e-5
    )


def test_ik_reaches_reachable_targets_and_respects_limits(arm_env):
    kin = arm_env.arms[0].kinematics
    rng = np.random.default_rng(1)
    qs = _random_q(rng, kin, 200)
    for q in qs:
        target = kin.fk(q)
        q_init = np.clip(q + rng.uniform(-0.1, 0.1, 6), kin.q_lower, kin.q_upper)
        found = kin.ik(target, q_init)
        sol, ok, pos_err, rot_err = found.q, found.converged, found.pos_err_m, found.rot_err_rad
        assert ok
        assert pos_err < 1e-4 and rot_err < 1e-3
        assert np.all(sol >= kin.q_lower) and np.all(sol <= kin.q_upper)
        reached = kin.fk_matrix(sol)
        np.testing.assert_allclose(reached[:3, 3], target[:3], atol=1e-4)


def test_ik_unreachable_target_is_flagged_best_effort(arm_env):
    kin = arm_env.arms[0].kinematics
    q0 = np.array([0.0, 1.5, 1.1, -1.2, 0.0, 0.0])
    found = kin.ik(np.array([2.0, 0.0, 0.3, 0.0, 0.0, 0.0]), q0)
    sol, ok, pos_err = found.q, found.converged, found.pos_err_m
    assert not ok
    assert np.isfinite(sol).all() and np.isfinite(pos_err)
    assert np.all(sol >= kin.q_lower) and np.all(sol <= kin.q_upper)
    assert pos_err < np.linalg.norm(kin.fk(q0)[:3] - [2.0, 0.0, 0.3])


def test_errors_are_value_errors_naming_the_problem():
    kin = _core.ArmKinematics.arx_r5()
    with pytest.raises(_core.ShapeError, match="q"):
        kin.fk(np.zeros(5))
    with pytest.raises(_core.NonFiniteError):
        kin.ik(np.array([0.3, 0, 0.2, np.nan, 0, 0]), np.zeros(6))
    assert issubclass(_core.CoreError, ValueError)
    with pytest.raises(TypeError):
        kin.fk("not an array")
    with pytest.raises(ValueError):
        _core.ArmKinematics(
            np.zeros((6, 3)),
            np.tile([1.0, 0, 0, 0], (6, 1)),
            np.zeros((6, 3)),  # zero axes are invalid
            np.zeros(3),
            np.array([1.0, 0, 0, 0]),
            -np.ones(6),
            np.ones(6),
        )


def test_pose_mismatch_and_angle_wrap():
    c = np.array([0.3, 0.1, 0.2, 0.0, 0.0, 0.1, 0.02])
    e = np.array([0.29, 0.1, 0.21, 0.0, 0.0, -0.1, 0.03])
    mm = _core.pose_mismatch(c, e)
    np.testing.assert_allclose(mm[:3], c[:3] - e[:3], atol=1e-12)
    np.testing.assert_allclose(mm[3:6], [0, 0, 0.2], atol=1e-12)  # yaw difference about z
    assert mm[6] == pytest.approx(-0.01)
    # Across the +-pi wrap the mismatch is the short way round.
    c2, e2 = c.copy(), e.copy()
    c2[5], e2[5] = np.pi - 0.05, -np.pi + 0.05
    assert _core.pose_mismatch(c2, e2)[5] == pytest.approx(-0.1)
    assert _core.wrap_angle(3 * np.pi / 2) == pytest.approx(-np.pi / 2)
