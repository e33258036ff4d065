"""Stage names and stage-wise starts (StageStart)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ec2c_gym
from ec2c_gym.chunking.runner import ChunkRunner
from ec2c_gym.envs.registry import MICROWAVE
from ec2c_gym.envs.wrappers import StageStart


@pytest.mark.parametrize("env_id", sorted(ec2c_gym.REGISTRY))
def test_every_task_reports_its_stage_names_in_order(env_id):
    env = gym.make(env_id)
    _, info = env.reset(seed=0)
    assert tuple(info["stages"]) == env.unwrapped.task.stage_names


def test_a_stage_start_is_the_operators_state_at_that_stage():
    env = StageStart(gym.make(MICROWAVE), "place")
    obs, info = env.reset(seed=3)
    assert info["stages"] == {"open": True, "grasp": True, "place": False, "close": False}
    again, _ = env.reset(seed=3)  # seeded and deterministic, bit for bit
    for key in ("state", "task_state"):
        np.testing.assert_array_equal(obs[key], again[key])
    other, _ = env.reset(seed=4)
    assert not np.array_equal(obs["task_state"], other["task_state"])
    first = StageStart(gym.make(MICROWAVE), "open")
    _, info = first.reset(seed=3)
    assert not any(info["stages"].values()) and first.unwrapped._tick == 0
    with pytest.raises(ValueError, match="stage must be one of"):
        StageStart(gym.make(MICROWAVE), "opened")


def test_the_operators_ticks_do_not_use_up_the_time_limit():
    env = StageStart(gym.make(MICROWAVE, max_episode_steps=50), "close")
    _, info = env.reset(seed=1)
    assert env.unwrapped._tick > 50  # the operator needed more than the whole limit
    hold = np.asarray(info["command"])
    for t in range(50):
        *_, terminated, truncated, info = env.step(hold)
        assert not terminated and truncated == (t == 49)


def test_a_chunk_runner_episode_from_a_stage_start():
    env = StageStart(gym.make(MICROWAVE, max_episode_steps=120), "grasp")

    def hold(obs, prefix=None, mask=None):
        return np.tile(obs["command"][-1], (30, 1))  # both arms' last command

    report = ChunkRunner(env, hold, mode="sync", latency=0.05).run_episode(2)
    assert report.stages["open"] and not report.stages["place"] and report.steps == 120
