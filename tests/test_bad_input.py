"""Nonsense input gets a clear TypeError or ValueError at the call site."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ec2c_gym import _core
from ec2c_gym.chunking.runner import ChunkRunner
from ec2c_gym.envs.registry import PLUG_CLEAR

ENV = PLUG_CLEAR


@pytest.fixture()
def env_and_command():
    env = gym.make(ENV)
    _, info = env.reset(seed=0)
    return env, info["command"]


@pytest.mark.parametrize(
    ("convert", "match"),
    [
        (lambda a: a.astype(bool), "real numbers"),
        (lambda a: a.astype(complex), "real numbers"),
        (lambda a: a.astype(str), "real numbers"),
        (lambda a: np.ma.masked_array(a, mask=[1, 0, 0, 0, 0, 0, 0]), "masked"),
        (lambda a: [None] * 7, "real numbers"),
    ],
)
def test_actions_that_are_not_real_numbers_are_type_errors(env_and_command, convert, match):
    env, command = env_and_command
    with pytest.raises(TypeError, match=match):
        env.step(convert(command))


def test_real_actions_of_any_numeric_type_are_accepted(env_and_command):
    env, command = env_and_command
    env.step(command.astype(np.float32))
    env.step(np.zeros(7, dtype=np.int64) + np.round(command).astype(np.int64))


def test_vector_env_rejects_the_same_actions():
    venv = gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point")
    _, info = venv.reset(seed=0)
    with pytest.raises(TypeError, match="real numbers"):
        venv.step(info["command"].astype(bool))


@pytest.mark.parametrize("name", ["horizon", "interp", "exec_horizon"])
def test_huge_ints_are_value_errors(name):
    env = gym.make(ENV)
    with pytest.raises(ValueError, match=name):
        ChunkRunner(env, lambda obs: np.zeros((30, 7)), **{name: 2**64})
    with pytest.raises(ValueError, match="obs_history"):
        gym.make(ENV, obs_history=2**63)


def test_the_executor_rejects_chunks_it_cannot_average():
    ex = _core.ChunkExecutor(1, horizon=4, exec_horizon=1, interp=1, mode="temporal_ensemble")
    ex.reset(np.zeros(1))
    ex.begin_inference(0)
    with pytest.raises(ValueError, match=r"chunk\[2, 0\]"):
        ex.deliver_chunk(np.array([[0.0], [1.0], [1.7e308], [0.0]]))


def test_arm_stack_refuses_current_before_reset_and_duplicate_layouts():
    stack = _core.ArmStack(
        [_core.ArmKinematics.arx_r5()], 1, "EC", np.full(7, -10.0), np.full(7, 10.0)
    )
    with pytest.raises(ValueError, match="reset"):
        stack.current()
    with pytest.raises(ValueError, match="twice"):
        stack.set_qpos_layout([0, 1, 2, 3, 4, 5], [5, 6])


@pytest.mark.parametrize("seed", [2**64, -1])
def test_latency_model_seeds_out_of_range_are_value_errors(seed):
    with pytest.raises(ValueError, match=r"seed: must be an integer in \[0, 2\*\*64\)"):
        _core.LatencyModel.fixed(0.1, seed)
    model = _core.LatencyModel.uniform(0.0, 0.1, 2**64 - 1)
    with pytest.raises(ValueError, match="seed"):
        model.reseed(seed)
