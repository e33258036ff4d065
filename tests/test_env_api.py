"""Gymnasium conformance of every registered id in every observation mode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from conftest import ENV_IDS, OBS_MODES, pose_noise
from gymnasium.utils.env_checker import check_env

from ec2c_gym.envs.registry import PLUG_BLIND, PLUG_CLEAR


def _home_command(info):
    return info["command"].copy()


@pytest.mark.parametrize("obs_mode", OBS_MODES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env(env_id, obs_mode):
    env = gym.make(env_id, obs_mode=obs_mode, obs_history=3)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("obs_mode", OBS_MODES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_observations_in_space_and_not_shared(env_id, obs_mode):
    env = gym.make(env_id, obs_mode=obs_mode, obs_history=4)
    obs, info = env.reset(seed=3)
    expected = {"E": {"execution"}, "C": {"command"}, "EC": {"execution", "command"}}[obs_mode]
    assert expected | {"state", "task_state"} == set(obs)
    rng = np.random.default_rng(0)
    prev = obs
    for _ in range(30):
        n_arms = env.unwrapped.n_arms
        action = _home_command(info) + pose_noise(rng, n_arms, 0.01, 0.02)
        obs, _, _, _, info = env.step(action)
        assert env.observation_space.contains(obs)
        for key in obs:
            assert not np.shares_memory(obs[key], prev[key]), key
        prev = obs
    for key in ("command", "execution", "mismatch"):
        assert info[key].shape == (7 * env.unwrapped.n_arms,)
    assert info["tcp_wrench"].shape == (6 * env.unwrapped.n_arms,)
    assert isinstance(info["stages"], dict) and isinstance(info["is_success"], bool)
    env.close()


def test_state_layout_follows_e_then_c():
    env = gym.make(PLUG_CLEAR, obs_mode="EC", obs_history=2)
    obs, info = env.reset(seed=0)
    for _ in range(5):
        obs, _, _, _, info = env.step(info["command"] + np.r_[0.01, 0, 0, 0, 0, 0, 0])
    rows = obs["state"].reshape(2, 14)
    np.testing.assert_array_equal(rows[:, :7], obs["execution"])
    np.testing.assert_array_equal(rows[:, 7:], obs["command"])
    np.testing.assert_array_equal(obs["execution"][-1], info["execution"])
    np.testing.assert_array_equal(obs["command"][-1], info["command"])


def test_history_shifts_by_exactly_one_tick_per_step():
    env = gym.make(PLUG_CLEAR, obs_mode="EC", obs_history=3)
    obs, info = env.reset(seed=0)
    e0 = info["execution"]
    assert (obs["execution"] == e0).all()
    seen = [e0]
    for k in range(1, 4):
        obs, _, _, _, info = env.step(info["command"] + np.r_[0.01 * k, 0, 0, 0, 0, 0, 0])
        seen.append(info["execution"])
        expected = ([e0] * 3 + seen[1:])[-3:]
        np.testing.assert_array_equal(obs["execution"], np.stack(expected))
        assert not np.array_equal(obs["execution"][-1], obs["execution"][-2])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_actions_bit_identical(env_id):
    def run():
        env = gym.make(env_id)
        obs, info = env.reset(seed=11)
        rng = np.random.default_rng(5)
        out = [obs]
        for _ in range(60):
            a = info["command"] + pose_noise(rng, env.unwrapped.n_arms, 0.01, 0.0)
            obs, _, _, _, info = env.step(a)
            out.append(obs)
        env.close()
        return out

    for a, b in zip(run(), run(), strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])


def test_reset_randomises_and_seeds():
    env = gym.make(PLUG_CLEAR)
    t1 = env.reset(seed=1)[0]["task_state"]
    t2 = env.reset(seed=2)[0]["task_state"]
    t1b = env.reset(seed=1)[0]["task_state"]
    assert not np.allclose(t1[7:], t2[7:], atol=1e-3)
    np.testing.assert_array_equal(t1, t1b)


INFO_KEYS = {
    "command",
    "execution",
    "mismatch",
    "tcp_wrench",
    "tcp_position",
    "stages",
    "is_success",
    "command_clipped",
    "ik_converged",
    "physics_unstable",
    *(f"reward_{t}" for t in ("reach", "grasp", "lift", "align", "insert", "success")),
}


def test_info_is_complete_whatever_the_observation_mode():
    env = gym.make(PLUG_BLIND, obs_mode="E", task_state=False)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"execution", "state"}
    assert set(info) == INFO_KEYS
    _, _, _, _, info = env.step(info["command"])
    assert set(info) == INFO_KEYS
    assert set(info["stages"]) == {"grasped", "aligned", "inserted"}


def test_unwrapped_exposes_mujoco_handles():
    env = gym.make(PLUG_CLEAR)
    u = env.unwrapped
    assert u.control_dt == pytest.approx(1 / 60)
    assert u.n_substeps * u.model.opt.timestep == pytest.approx(u.control_dt)
    assert u.data.qpos.shape == (u.model.nq,)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_version_history_ends_at_the_ids_version(env_id):
    import re

    from ec2c_gym.envs.registry import REGISTRY, VERSION
    from ec2c_gym.envs.versions import version_history

    doc = REGISTRY[env_id].env_class.__doc__
    history = doc[doc.index("## Version History") :]
    versions = [int(v) for v in re.findall(r"^\s*\* v(\d+):", history, re.MULTILINE)]
    own = int(env_id.rsplit("-v", 1)[1])
    assert versions == list(range(own, -1, -1)) and own >= VERSION
    with pytest.raises(ValueError, match="unknown versions"):
        version_history(v3b="a version that is not one")
    with pytest.raises(ValueError, match="unknown versions"):
        version_history(**{f"v{VERSION + 1}x": "text"})
