"""The wipe task: solvable by pressing first, erases only under force, fails if pushed away."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

from ec2c_gym.envs.registry import WIPE
from ec2c_gym.operators import Replay, WipeOperator, rollout
from ec2c_gym.tasks.wipe import ERASE_FORCE_N, ERASE_HOLD_TICKS, PUSH_LIMIT_M, TOP_Z

EPISODES = 50


@pytest.mark.slow
def test_operator_strict_success_rate():
    env = gym.make(WIPE)
    strict = effective = pushed = 0
    for seed in range(EPISODES):
        ep = rollout(env, WipeOperator(), seed, record=False)
        strict += ep.success
        effective += ep.stages["effective"]
        pushed += ep.stages["pushed_away"]
    print(f"{WIPE}: operator strict {strict}/{EPISODES}, effective {effective}/{EPISODES}")
    assert strict >= 0.8 * EPISODES
    assert pushed == 0


@pytest.mark.slow
def test_wiping_at_the_surface_leaves_residue():
    """Without a pressing offset (command at the surface) the servo's sag alone is too weak."""
    env = gym.make(WIPE)
    fractions = []
    for seed in range(3):
        rollout(env, WipeOperator(press_force=None), seed, record=False)
        fractions.append(env.unwrapped.task.fraction_erased(env.unwrapped.record))
    print(f"no pressing offset: erased {fractions}")
    assert max(fractions) < 0.5  # not even effective


@pytest.mark.slow
def test_command_replay_wipes_and_execution_replay_leaves_residue():
    env = gym.make(WIPE)
    for seed in range(2):
        ep = rollout(env, WipeOperator(), seed)
        assert ep.success
        assert rollout(env, Replay(ep.commands), seed, record=False).success
        exe = rollout(env, Replay(ep.executions), seed, record=False)
        erased = env.unwrapped.task.fraction_erased(env.unwrapped.record)
        print(f"seed {seed}: execution replay erased {erased:.2f}")
        assert not exe.success and erased < 0.5


def test_erases_only_while_sliding_with_enough_force():
    env = gym.make(WIPE, render_mode="rgb_array", render_size=(64, 64))
    obs, info = env.reset(seed=0)
    op = WipeOperator()
    op.reset(env, obs, info)
    u = env.unwrapped
    while op.phase != "wipe":
        obs, _, term, trunc, info = env.step(op(obs, info))
        assert not (term or trunc)
        if not info["stages"]["pressing"]:
            # Touching or pressing lightly erases nothing.
            assert u.task.fraction_erased(u.record) == 0.0
    # Pressing hard but not moving: nothing is erased.
    hold = info["command"].copy()
    for _ in range(30):
        obs, _, _, _, info = env.step(hold)
    assert info["stages"]["pressing"] and u.task.pad_force(u.data)[2] >= ERASE_FORCE_N
    assert u.task.fraction_erased(u.record) == 0.0
    # Sliding while pressing erases, and erased cells disappear from the render.
    for _ in range(240):
        obs, _, term, _, info = env.step(op(obs, info))
        if term:
            break
    assert u.task.fraction_erased(u.record) > 0.0
    erased = u.task.marks(u.record) & ~u.task.remaining(u.record)
    env.render()
    assert (u.model.geom_rgba[u.task.ink[erased], 3] == 0.0).all()
    assert (u.model.geom_rgba[u.task.ink[u.task.remaining(u.record)], 3] == 1.0).all()


def test_pressing_too_hard_pushes_the_body_away_and_fails():
    env = gym.make(WIPE)
    obs, info = env.reset(seed=0)
    op = WipeOperator(press_force=40.0)
    op.reset(env, obs, info)
    u = env.unwrapped
    for _ in range(1500):
        obs, _, term, trunc, info = env.step(op(obs, info))
        if term or trunc:
            break
    assert term and not info["is_success"]
    assert info["stages"]["pushed_away"]
    assert u.task.displacement(u.record) > PUSH_LIMIT_M


def test_ink_and_microwave_are_randomised_and_reset():
    env = gym.make(WIPE)
    u = env.unwrapped
    seen = []
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        seen.append(u.task.marks(u.record))
        assert u.task.fraction_erased(u.record) == 0.0 and u.task.marks(u.record).sum() >= 4
        assert (u.model.geom_rgba[u.task.ink, 3] == u.task.marks(u.record)).all()
        assert obs["task_state"][9] == 1.0  # all ink remains
    assert len({m.tobytes() for m in seen}) == 5
    xy = []
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        xy.append(obs["task_state"][:2])
    assert np.std(xy, axis=0).min() > 0.005


def test_masses_come_from_keywords_without_compounding():
    env = gym.make(WIPE, microwave_mass=5.0, wiper_mass=0.2, payload_mass=0.5)
    u = env.unwrapped
    for seed in range(3):
        env.reset(seed=seed)
        assert u.model.body("microwave_body").mass[0] == pytest.approx(5.0)
        assert u.model.body("wiper").mass[0] == pytest.approx(0.2)
        assert u.model.body("payload").mass[0] == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"microwave_mass": 0.0}, "microwave_mass"),
        ({"microwave_mass": float("nan")}, "microwave_mass"),
        ({"wiper_mass": 1.0}, "wiper_mass"),
        ({"wiper_mass": -0.1}, "wiper_mass"),
    ],
)
def test_bad_keyword_arguments_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make(WIPE, **kwargs)


def test_tcp_wrench_sees_the_pressing_force():
    env = gym.make(WIPE)
    obs, info = env.reset(seed=0)
    op = WipeOperator()
    op.reset(env, obs, info)
    while op.phase != "wipe":
        obs, _, _, _, info = env.step(op(obs, info))
    # The welded wiper presses down: the reaction on the tool is up, as large as the pad's.
    pad = env.unwrapped.task.pad_force(env.unwrapped.data)
    assert info["tcp_wrench"][2] > 0.8 * ERASE_FORCE_N
    assert info["tcp_wrench"][2] == pytest.approx(pad[2], rel=0.05)


def _pad_data(u, force_n):
    """A stand-in for the simulation state: the real scene, with the pad's contact force set."""
    d = u.data
    data = SimpleNamespace(
        qpos=d.qpos.copy(),
        qvel=d.qvel.copy(),
        eq_active=d.eq_active.copy(),
        site_xpos=d.site_xpos.copy(),
        xpos=d.xpos.copy(),
        xmat=d.xmat.copy(),
        geom_xpos=d.geom_xpos.copy(),
        geom_xmat=d.geom_xmat.copy(),
        sensordata=d.sensordata.copy(),
        cam_xpos=d.cam_xpos.copy(),
        cam_xmat=d.cam_xmat.copy(),
    )
    adr = u.task.pad_adr
    data.sensordata[adr : adr + 4] = (1.0, 0.0, 0.0, -force_n)  # the top pushes the pad up
    return data


@pytest.mark.parametrize(
    ("force", "ticks", "step_m", "tilt_rad", "erases"),
    [
        (20.0, ERASE_HOLD_TICKS - 1, 0.001, 0.0, False),  # not held long enough
        (20.0, ERASE_HOLD_TICKS + 3, 0.001, 0.0, True),  # a wipe
        (200.0, 30, 0.001, 0.0, False),  # a strike, harder than anyone wipes
        (20.0, 30, 0.02, 0.0, False),  # a swipe at 1.2 m/s
        (20.0, 30, 0.001, 0.6, False),  # the pad on its edge
    ],
)
def test_only_a_sustained_flat_wipe_in_the_force_and_speed_range_erases(
    force, ticks, step_m, tilt_rad, erases
):
    env = gym.make(WIPE)
    env.reset(seed=0)
    u = env.unwrapped
    task, record = u.task, u.record
    data = _pad_data(u, force)
    # Slide the pad across the first marked cell along the body's y axis, in the body's frame.
    body = task.mw_body
    first = np.stack((task.cell_x, task.cell_y))[:, record.marks][:, 0]
    start = data.xpos[body].copy()
    rot = data.xmat[body].reshape(3, 3)
    c, s = np.cos(tilt_rad), np.sin(tilt_rad)
    data.geom_xmat[task.pad] = (rot @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])).ravel()
    for k in range(ticks):
        uv = first + np.array([0.0, step_m * (k - ticks // 2)])
        data.geom_xpos[task.pad] = start + rot @ np.array([uv[0], uv[1], TOP_Z])
        task.update(data, record)
    assert (u.task.fraction_erased(u.record) > 0.0) == erases


def test_the_erase_threshold_is_a_keyword_that_decides_erasing():
    from ec2c_gym.envs.episode import run_episode
    from ec2c_gym.operators import make_operator

    outcomes = {}
    for force in (10.0, 25.0):
        env = gym.make(WIPE, erase_force=force)
        assert env.unwrapped.task.erase_force == force
        outcomes[force] = run_episode(env, make_operator(WIPE), seed=1)
    # The scripted press erases at the default threshold and leaves the ink at 25 N.
    assert outcomes[10.0].success and not outcomes[25.0].success
    assert not outcomes[25.0].stages["effective"]
    with pytest.raises(ValueError, match="erase_force"):
        gym.make(WIPE, erase_force=1.0)
