"""The bimanual microwave: stages, latch mechanism, and the E2E button failure."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from ec2c_gym.envs.registry import MICROWAVE
from ec2c_gym.operators import MicrowaveOperator, Replay, rollout
from ec2c_gym.tasks.microwave import BUTTON_TRIGGER_M

EPISODES = 50


@pytest.mark.slow
def test_operator_completes_every_stage():
    env = gym.make(MICROWAVE)
    counts = dict.fromkeys(("open", "grasp", "place", "close"), 0)
    for seed in range(EPISODES):
        ep = rollout(env, MicrowaveOperator(), seed, record=False)
        for k in counts:
            counts[k] += ep.stages[k]
    print("microwave stages over", EPISODES, counts)
    for stage, n in counts.items():
        assert n >= 0.8 * EPISODES, stage


@pytest.mark.slow
def test_execution_replay_never_opens_the_door_command_replay_does():
    env = gym.make(MICROWAVE)
    for seed in range(3):
        ep = rollout(env, MicrowaveOperator(), seed)
        assert ep.success
        depth: list[float] = []

        def record_depth(e, obs, info, depth=depth):
            depth.append(e.unwrapped.task.button_depth(e.unwrapped.data))

        exe = rollout(env, Replay(ep.executions), seed, record=False, on_step=record_depth)
        cmd = rollout(env, Replay(ep.commands), seed, record=False)
        assert cmd.stages["open"] and cmd.success
        assert not exe.stages["open"]
        # The cloned execution stops short of the trigger depth: no contact-generating offset.
        assert 0.001 < max(depth) < BUTTON_TRIGGER_M


def test_button_needs_about_ten_newtons():
    env = gym.make(MICROWAVE)
    env.reset(seed=0)
    u = env.unwrapped
    m, d = u.model, u.data
    button = m.body("button").id
    depth = {}
    for force in (8.0, 11.0):
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        d.xfrc_applied[button, 0] = force
        mujoco.mj_step(m, d, 480)
        depth[force] = u.task.button_depth(u.data)
    assert depth[8.0] < BUTTON_TRIGGER_M < depth[11.0]


def test_latch_holds_until_triggered_and_reengages_on_close():
    env = gym.make(MICROWAVE)
    _, info = env.reset(seed=0)
    u = env.unwrapped
    hold = info["command"]
    for _ in range(60):
        env.step(hold)
    assert u.task.latched(u.data) and u.task.door_angle(u.data) < 0.01
    button = u.model.body("button").id
    u.data.xfrc_applied[button, 0] = 8.0  # below the trigger force: stays latched
    for _ in range(30):
        env.step(hold)
    assert u.task.latched(u.data)
    u.data.xfrc_applied[button, 0] = 12.0
    for _ in range(30):
        env.step(hold)
    assert not u.task.latched(u.data)
    u.data.xfrc_applied[button, 0] = 0.0
    for _ in range(90):
        _, _, _, _, info = env.step(hold)
    assert u.task.door_angle(u.data) > 1.0 and info["stages"]["open"]
    assert not info["stages"]["close"]
    # Shut it by hand: the latch engages again.
    u.data.qpos[u.task.door_qpos] = 0.0
    u.data.qvel[m_dof(u, "door_hinge")] = 0.0
    _, _, _, _, info = env.step(hold)
    assert u.task.latched(u.data) and info["stages"]["close"]
    assert not info["is_success"]  # the object is still on the table


def m_dof(u, joint: str) -> int:
    return int(u.model.joint(joint).dofadr[0])


def test_two_arms_in_their_own_base_frames():
    exact = {"encoder_resolution": 0.0, "encoder_noise": 0.0}
    env = gym.make(MICROWAVE, obs_mode="EC", **exact)
    obs, info = env.reset(seed=0)
    assert env.action_space.shape == (14,)
    assert obs["execution"].shape == (1, 14) and obs["state"].shape == (28,)
    # Both arms start in the same pose relative to their own bases.
    np.testing.assert_allclose(info["execution"][:7], info["execution"][7:], atol=1e-9)
    assert info["tcp_wrench"].shape == (12,)


def test_payload_reaches_both_arms():
    env = gym.make(MICROWAVE, payload_mass=0.5)
    m = env.unwrapped.model
    assert m.body("left/payload").mass[0] == pytest.approx(0.5)
    assert m.body("right/payload").mass[0] == pytest.approx(0.5)


def test_bad_object_mass():
    with pytest.raises(ValueError, match="object_mass"):
        gym.make(MICROWAVE, object_mass=-1.0)
