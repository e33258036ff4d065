"""Bad input raises or is clipped and flagged; physics faults truncate, never crash or NaN."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from conftest import ENV_IDS

from ec2c_gym import ControllerConfig, ObservationConfig, PlugClearEnv
from ec2c_gym.envs.registry import PLUG_CLEAR


@pytest.fixture(params=ENV_IDS)
def env(request):
    e = gym.make(request.param)
    yield e
    e.close()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises(env, bad):
    _, info = env.reset(seed=0)
    action = info["command"].copy()
    action[2] = bad
    with pytest.raises(ValueError, match="finite"):
        env.step(action)


@pytest.mark.parametrize("shape", ["one short", "one long", "row", "extra arm"])
def test_wrong_shape_action_raises(env, shape):
    env.reset(seed=0)
    n = env.action_space.shape[0]
    bad = {"one short": (n - 1,), "one long": (n + 1,), "row": (1, n), "extra arm": (n + 7,)}
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(bad[shape]))


def test_non_numeric_action_raises_type_or_value_error(env):
    env.reset(seed=0)
    with pytest.raises((TypeError, ValueError)):
        env.step(["a"] * 7)


def test_out_of_workspace_command_is_clipped_and_flagged(env):
    _, info = env.reset(seed=0)
    _, _, _, _, info = env.step(info["command"])
    assert not info["command_clipped"]
    action = info["command"].copy()
    action[0] = 5.0  # far outside the workspace
    action[6] = 0.5  # wider than the gripper opens
    _, _, _, _, info = env.step(action)
    assert info["command_clipped"]
    high = env.unwrapped.action_space.high
    assert info["command"][0] == pytest.approx(high[0])
    assert info["command"][6] == pytest.approx(high[6])
    assert np.isfinite(info["execution"]).all()


def test_step_before_reset_raises(env):
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(np.zeros(7))


def test_physics_instability_truncates_with_last_valid_observation(env):
    obs, info = env.reset(seed=0)
    obs, _, _, _, info = env.step(info["command"])
    u = env.unwrapped
    u.data.qvel[:] = 1e12  # an exploding state, as a bad contact or gain would produce
    obs2, _, terminated, truncated, info2 = env.step(info["command"])
    assert truncated and not terminated
    assert info2["physics_unstable"]
    for key, value in obs2.items():
        assert np.isfinite(value).all()
        np.testing.assert_array_equal(value, obs[key])
    assert np.isfinite(info2["execution"]).all()
    with pytest.raises(RuntimeError, match="reset"):
        u.step(info["command"])
    env.reset(seed=1)  # and the env recovers
    _, _, _, _, info3 = env.step(info["command"])
    assert not info3["physics_unstable"]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gain_scale": 0.0}, "gain_scale"),
        ({"gravcomp_scale": 1.5}, "gravcomp_scale"),
        ({"command_delay": -0.01}, "command_delay"),
        ({"command_delay": 1.0}, "command_delay"),
        ({"payload_mass": -0.1}, "payload_mass"),
        ({"payload_mass": float("nan")}, "payload_mass"),
        ({"obs_mode": "CE"}, "obs_mode"),
        ({"obs_history": 0}, "obs_history"),
        ({"cameras": ("nope",)}, "camera"),
        ({"plug_mass": 0.0}, "plug_mass"),
    ],
)
def test_bad_keyword_arguments_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make(PLUG_CLEAR, **kwargs)


def test_unsupported_render_mode_raises():
    with pytest.raises(ValueError, match="render_mode"):
        PlugClearEnv(render_mode="human")


def test_bad_argument_types_raise_type_error():
    with pytest.raises(TypeError, match="gain_scale"):
        ControllerConfig(gain_scale="1")
    with pytest.raises(TypeError, match="obs_history"):
        ObservationConfig(obs_history=1.5)
