"""A policy's memory of its own observations: wrapper, training view, training, evaluation."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from readme_blocks import doc_blocks

import ec2c_gym  # noqa: F401
from ec2c_gym.envs.memory import ObservationMemory, memory_offsets
from ec2c_gym.envs.registry import PLUG_BLIND

ENV = PLUG_BLIND
COLUMNS = ("execution", "command")


def _frame(obs):
    return np.concatenate([obs["execution"][-1], obs["command"][-1], obs["task_state"]])


def test_the_memory_holds_the_ticks_stride_apart_oldest_first():
    env = ObservationMemory(gym.make(ENV, obs_mode="EC"), 3, 4, COLUMNS)
    obs, _ = env.reset(seed=5)
    first = _frame(obs)
    assert env.observation_space.contains(obs)
    assert np.array_equal(obs["memory"], np.tile(first, 3))  # before tick 0: the first frame
    seen, action = [first], obs["command"][-1].copy()
    for _ in range(30):
        action[2] -= 0.001
        obs, *_ = env.step(action)
        seen.append(_frame(obs))
        t = len(seen) - 1
        want = [seen[max(0, t + o)] for o in memory_offsets(3, 4)]
        assert np.array_equal(obs["memory"], np.concatenate(want))
        assert env.observation_space.contains(obs)
    obs, _ = env.reset(seed=6)  # a reset forgets the last episode
    assert np.array_equal(obs["memory"], np.tile(_frame(obs), 3))
    env.close()


def test_bad_memories_are_refused():
    with pytest.raises(ValueError, match="memory"):
        ObservationMemory(gym.make(ENV), 0, 15)
    with pytest.raises(ValueError, match="memory_stride"):
        ObservationMemory(gym.make(ENV), 4, 0)
    with pytest.raises(ValueError, match="task_state"):
        ObservationMemory(gym.make(ENV, task_state=False), 4, 15)
    with pytest.raises(ValueError, match="command"):
        ObservationMemory(gym.make(ENV, obs_mode="E"), 4, 15, COLUMNS)


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    from ec2c_gym.datasets.record import record

    out = tmp_path_factory.mktemp("memory") / "blind"
    record(ENV, 2, out, progress=False)
    return out


@pytest.mark.lerobot
@pytest.mark.parametrize("of", ["all", "task"])
def test_training_reads_the_memory_the_env_gives(data, of):
    """Replaying a recorded episode's commands, the wrapped env's task state and memory equal
    the training view's ``observation.environment_state``, frame by frame."""
    import torch

    from ec2c_gym.datasets.training_view import TrainingView

    view = TrainingView(
        data, "EC2C", 1, 8, step=3, environment_state=True, memory=3, memory_stride=5, memory_of=of
    )
    items = np.nonzero(view.episode_of_item == 0)[0]
    env_state = view.batch(torch.as_tensor(items))["observation.environment_state"].numpy()
    assert torch.equal(
        view[int(items[7])]["observation.environment_state"], torch.tensor(env_state[7])
    )
    frames = pd.concat(pd.read_parquet(f) for f in sorted((data / "data").rglob("*.parquet")))
    actions = np.stack(frames[frames.episode_index == 0]["action"].to_numpy())
    seed = json.loads((data / "meta" / "ec2c_episodes.jsonl").read_text().splitlines()[0])["seed"]
    env = ObservationMemory(gym.make(ENV, obs_mode="EC"), 3, 5, COLUMNS if of == "all" else ())
    obs, _ = env.reset(seed=seed)
    for t in range(120):  # float32 commands replay the episode to ~1e-7 this far
        mine = np.concatenate([obs["task_state"], obs["memory"]])
        np.testing.assert_allclose(mine, env_state[t], atol=1e-5, err_msg=f"frame {t}")
        obs, *_ = env.step(actions[t])
    env.close()


@pytest.mark.lerobot
def test_a_memory_policy_trains_evaluates_and_keeps_its_memory_in_its_spec(data, tmp_path):
    from ec2c_gym.policies.checkpoint import CheckpointPolicy
    from ec2c_gym.policies.evaluate import evaluate
    from ec2c_gym.policies.spec import run_spec
    from ec2c_gym.policies.train import TrainError, train

    run = tmp_path / "run"
    train(data, "E2C", run, steps=8, eval_every=4, progress=False, memory=4, memory_stride=10)
    spec = run_spec(run)
    assert (spec.memory, spec.memory_stride) == (4, 10)
    policy = CheckpointPolicy(run / "pretrained_model")
    n = policy.policy.config.input_features["observation.environment_state"].shape[0]
    env = spec.wrap(gym.make(ENV, **spec.env_kwargs()))
    obs, _ = env.reset(seed=1_000_000)
    assert (
        n
        == obs["task_state"].size + obs["memory"].size
        == obs["task_state"].size + 4 * (7 + obs["task_state"].size)
    )  # E2C remembers E (7) and the task state
    assert policy(obs).shape == (spec.t_pred, 7)
    with pytest.raises(ValueError, match="memory"):
        policy({k: v for k, v in obs.items() if k != "memory"})
    env.close()
    summary = evaluate(run, episodes=1, progress=False)
    assert summary.success.n == 1
    task_only = tmp_path / "task"
    train(data, "EC2C", task_only, steps=4, progress=False, memory=2, memory_of="task")
    spec = run_spec(task_only)
    env = spec.wrap(gym.make(ENV, **spec.env_kwargs()))
    obs, _ = env.reset(seed=1_000_000)
    assert obs["memory"].size == 2 * obs["task_state"].size  # the task state alone
    assert CheckpointPolicy(task_only / "pretrained_model")(obs).shape == (spec.t_pred, 7)
    env.close()
    summary = evaluate(task_only, episodes=1, progress=False)
    assert summary.success.n == 1
    with pytest.raises(TrainError, match="memory"):
        train(data, "E2C", tmp_path / "bad", steps=2, progress=False, memory=-1)
    with pytest.raises(TrainError, match="memory_stride"):
        train(data, "E2C", tmp_path / "bad", steps=2, progress=False, memory=2, memory_stride=0)
    with pytest.raises(TrainError, match="memory_of"):
        train(data, "E2C", tmp_path / "bad", steps=2, progress=False, memory=2, memory_of="c")
    with pytest.raises(TrainError, match="obs='state'"):
        train(data, "E2C", tmp_path / "bad", steps=2, progress=False, memory=2, obs="images")
    assert not (tmp_path / "bad").exists()


def test_the_docs_memory_example_runs_as_written(capsys):
    (block,) = doc_blocks("python", "from ec2c_gym.envs.memory import ObservationMemory")
    exec(compile(block, "docs/policies.md", "exec"), {})
    n = gym.make(ENV).observation_space["task_state"].shape[0]
    assert capsys.readouterr().out.strip() == f"({8 * (14 + n)},)"
