"""Visual conditions A1 / A2: the same dynamics and task state, another look."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import ec2c_gym
from ec2c_gym.envs.registry import PLUG_CLEAR
from ec2c_gym.envs.visual import LOOKS

ENV = PLUG_CLEAR


def _env(condition: str, **kw):
    return gym.make(
        ENV, cameras=("wrist",), image_size=(32, 32), visual_condition=condition, **kw
    ).unwrapped


@pytest.mark.parametrize("env_id", sorted(ec2c_gym.REGISTRY))
def test_a1_is_the_scene_as_modelled(env_id):
    """Applying A1 writes the MJCF's own light, headlight and table values (nothing changes)."""
    compiled = gym.make(env_id).unwrapped.task.load_model()
    look, light = LOOKS["A1"], compiled.light("key").id
    table = compiled.material("table").id
    np.testing.assert_allclose(compiled.light_pos[light], look.light_pos)
    direction = np.asarray(look.light_dir) / np.linalg.norm(look.light_dir)
    np.testing.assert_allclose(compiled.light_dir[light], direction, atol=1e-6)
    np.testing.assert_allclose(compiled.light_diffuse[light], look.light_diffuse, atol=1e-6)
    np.testing.assert_allclose(compiled.vis.headlight.diffuse, look.headlight_diffuse, atol=1e-6)
    np.testing.assert_allclose(compiled.vis.headlight.ambient, look.headlight_ambient, atol=1e-6)
    np.testing.assert_allclose(compiled.mat_rgba[table], look.table_rgba)
    np.testing.assert_allclose(compiled.mat_texrepeat[table], look.table_texrepeat)


def test_a2_changes_what_the_camera_shows_and_nothing_else():
    a1, a2 = _env("A1"), _env("A2")
    o1, i1 = a1.reset(seed=5)
    o2, i2 = a2.reset(seed=5)
    assert a1.episode_remount is None and a2.episode_remount.shape == (1, 6)
    assert np.abs(a2.episode_remount[:, :3]).max() <= 0.005
    assert np.abs(a2.episode_remount[:, 3:]).max() <= np.deg2rad(2.0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = i1["command"] + rng.normal(0, 0.003, i1["command"].shape)
        o1, _, _, _, i1 = a1.step(action)
        o2, _, _, _, i2 = a2.step(action)
        np.testing.assert_array_equal(o1["task_state"], o2["task_state"])
        np.testing.assert_array_equal(i1["execution"], i2["execution"])
        np.testing.assert_array_equal(a1.data.cam_xpos, a2.data.cam_xpos)
    diff = np.abs(o1["images"]["wrist"].astype(float) - o2["images"]["wrist"]).mean()
    assert diff > 10.0, diff


def test_the_remount_is_drawn_per_episode_and_moves_the_view():
    env = _env("A2")
    env.reset(seed=1)
    first = env.episode_remount.copy()
    env.reset(seed=2)
    assert not np.allclose(first, env.episode_remount)
    env.reset(seed=1)
    np.testing.assert_array_equal(first, env.episode_remount)
    # The remount alone (A2's look, no remount) moves the image.
    remounted = env._render_camera_image("wrist", (32, 32))
    with env.visual.remounted(env.model, env.data, env.episode_remount):
        shown = env._render_camera_image("wrist", (32, 32))
    assert np.abs(shown.astype(float) - remounted).mean() > 1.0
    cam = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_CAMERA, "wrist")
    np.testing.assert_array_equal(env.model.cam_pos[cam], env.visual._pos[0])


def test_a_snapshot_keeps_the_remount():
    env = _env("A2")
    env.reset(seed=3)
    state = env.get_state()
    obs, *_ = env.step(env._last[1]["command"])
    env.reset(seed=9)
    env.set_state(state)
    again, *_ = env.step(state.last[1]["command"])
    np.testing.assert_array_equal(obs["images"]["wrist"], again["images"]["wrist"])


def test_an_unknown_condition_is_refused():
    with pytest.raises(ValueError, match="visual_condition must be one of"):
        gym.make(ENV, visual_condition="B2")
