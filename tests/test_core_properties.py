"""Property-based tests (Hypothesis) of the Python API of the Rust core: for any input, each call
either returns finite values in their documented ranges or raises ValueError, never anything
else, and a rejected call changes nothing."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ec2c_gym import _core
from ec2c_gym.robot.constants import WORKSPACE_HIGH, WORKSPACE_LOW

KIN = _core.ArmKinematics.arx_r5()
LOW, HIGH = KIN.q_lower, KIN.q_upper
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


def _stack() -> _core.ArmStack:
    s = _core.ArmStack([KIN], 3, "EC", np.array(WORKSPACE_LOW), np.array(WORKSPACE_HIGH))
    s.reset(np.array([0.0, 1.0, 0.8, 0.2, 0.0, 0.0]), np.array([0.02]))
    return s


@settings(max_examples=300, deadline=None)
@given(st.lists(floats, min_size=0, max_size=9))
def test_command_accepts_or_rejects_without_side_effects(values):
    s = _stack()
    before = s.current()
    try:
        sent = s.command(np.array(values, dtype=np.float64))
        targets, widths = sent.joint_targets, sent.gripper_targets
    except ValueError:
        after = s.current()
        assert all(np.array_equal(before[k], after[k]) for k in before)
        return
    assert len(values) == 7 and all(math.isfinite(v) for v in values)
    assert np.isfinite(targets).all() and np.isfinite(widths).all()
    c = s.current()["command_now"]
    assert (c >= np.array(WORKSPACE_LOW) - 1e-12).all()
    assert (c <= np.array(WORKSPACE_HIGH) + 1e-12).all()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6))
def test_fk_of_any_configuration_is_a_finite_pose_within_reach(u):
    q = LOW + np.array(u) * (HIGH - LOW)
    p = KIN.fk(q)
    assert np.isfinite(p).all() and np.linalg.norm(p[:3]) < 1.0
    assert -math.pi / 2 - 1e-9 <= p[4] <= math.pi / 2 + 1e-9


@settings(max_examples=300, deadline=None)
@given(floats)
def test_wrap_angle_is_in_range_or_rejects_non_finite(x):
    try:
        w = _core.wrap_angle(x)
    except ValueError:
        assert not math.isfinite(x)
        return
    assert -math.pi < w <= math.pi


@settings(max_examples=200, deadline=None)
@given(st.lists(finite, min_size=7, max_size=7), st.lists(finite, min_size=7, max_size=7))
def test_mismatch_is_finite_and_zero_for_equal_poses(c, e):
    m = _core.pose_mismatch(np.array(c), np.array(e))
    assert np.isfinite(m).all()
    assert np.allclose(_core.pose_mismatch(np.array(c), np.array(c)), 0.0, atol=1e-9)


@settings(max_examples=150, deadline=None)
@given(
    st.sampled_from(["sync", "naive_async", "temporal_ensemble", "inpaint"]),
    st.lists(st.tuples(st.integers(0, 3), st.integers(0, 40), finite), max_size=60),
)
def test_the_executor_emits_only_finite_commands_for_any_call_sequence(mode, ops):
    e = 1 if mode == "temporal_ensemble" else 4
    ex = _core.ChunkExecutor(2, horizon=8, exec_horizon=e, interp=2, mode=mode)
    ex.reset(np.zeros(2))
    for op, d, v in ops:
        try:
            if op == 0:
                ex.begin_inference(d)
            elif op == 1:
                ex.deliver_chunk(np.full((8, 2), v))
            else:
                assert np.isfinite(ex.tick()).all()
        except ValueError:
            pass
