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
from ec2c_gym.envs.memory import KeptEstimate, ObservationMemory, kept_track, memory_offsets
from ec2c_gym.envs.registry import PLUG_BLIND, PLUG_CLEAR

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


def test_the_kept_estimate_holds_the_holes_last_seen_clear():
    """Along a PlugBlind episode of its scripted operator, ``obs["kept"]`` is the current hole
    estimate while the holes show clear and the estimate of the last such frame while they do
    not; under the occlusion it differs from the current (blurred) estimate by the blind
    error. The recording side's :func:`kept_track` gives the same numbers."""
    from ec2c_gym.operators.lookup import make_operator

    env = KeptEstimate(gym.make(ENV, obs_mode="E", task_state=True))
    task, centre = env.task, env.task.state_slices["hole_centre"]
    operator = make_operator(ENV)
    obs, info = env.reset(seed=3)
    operator.reset(env, obs, info)
    states, kept, done = [], [], False
    while not done:
        assert env.observation_space.contains(obs)
        states.append(obs["task_state"])
        kept.append(obs["kept"])
        obs, _, terminated, truncated, info = env.step(operator(obs, info))
        done = terminated or truncated
    assert info["is_success"]
    states, kept = np.array(states), np.array(kept)
    clear = np.array([task.holes_clear(s) for s in states])
    assert clear.any() and not clear.all()
    last = None
    for s, k, c in zip(states, kept, clear, strict=True):
        last = s[centre] if c or last is None else last
        np.testing.assert_array_equal(k, last)
    apart = np.linalg.norm(kept[~clear, :2] - states[~clear][:, centre][:, :2], axis=1)
    assert apart.max() > 1.5e-3  # PlugBlind's blind error: 2-4 mm
    starts = np.zeros(len(states), bool)
    starts[0] = True
    np.testing.assert_array_equal(kept_track(task, states, starts), kept)
    env.close()


def test_a_task_that_keeps_nothing_has_no_kept_estimate():
    with pytest.raises(ValueError, match="keeps nothing"):
        KeptEstimate(gym.make(PLUG_CLEAR, task_state=True))
    with pytest.raises(ValueError, match="task_state"):
        KeptEstimate(gym.make(ENV, task_state=False))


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
def test_training_reads_the_kept_estimate_the_env_gives(data):
    """The view's kept estimate (after the memory) is the wrapped env's on a replayed episode,
    and its task state and memory are unchanged by it."""
    import torch

    from ec2c_gym.datasets.training_view import TrainingView
    from ec2c_gym.envs.memory import kept_task

    args = (data, "E2C", 1, 8)
    kw = {"step": 3, "environment_state": True, "memory": 2, "memory_stride": 5}
    view = TrainingView(*args, **kw, kept=kept_task(ENV))
    plain = TrainingView(*args, **kw)
    items = torch.as_tensor(np.nonzero(view.episode_of_item == 0)[0])
    env_state = view.batch(items)["observation.environment_state"].numpy()
    n = plain.stats["observation.environment_state"]["mean"].size
    assert view.input_features["observation.environment_state"].shape == (n + 3,)
    assert view.stats["observation.environment_state"]["mean"].shape == (n + 3,)
    np.testing.assert_array_equal(
        env_state[:, :n], plain.batch(items)["observation.environment_state"].numpy()
    )
    assert torch.equal(view[int(items[9])]["observation.environment_state"],
                       torch.tensor(env_state[9]))  # fmt: skip
    frames = pd.concat(pd.read_parquet(f) for f in sorted((data / "data").rglob("*.parquet")))
    actions = np.stack(frames[frames.episode_index == 0]["action"].to_numpy())
    seed = json.loads((data / "meta" / "ec2c_episodes.jsonl").read_text().splitlines()[0])["seed"]
    env = KeptEstimate(gym.make(ENV, obs_mode="E", task_state=True))
    obs, _ = env.reset(seed=seed)
    for t in range(120):
        np.testing.assert_allclose(obs["kept"], env_state[t, n:], atol=1e-5, err_msg=f"frame {t}")
        obs, *_ = env.step(actions[t])
    env.close()


@pytest.mark.lerobot
def test_a_kept_policy_trains_evaluates_and_keeps_it_in_its_spec(data, tmp_path):
    from ec2c_gym.datasets.record import record
    from ec2c_gym.policies.checkpoint import CheckpointPolicy
    from ec2c_gym.policies.evaluate import evaluate
    from ec2c_gym.policies.spec import run_spec
    from ec2c_gym.policies.train import TrainError, train

    run = tmp_path / "run"
    train(data, "EC2C", run, steps=4, progress=False, memory=2, memory_of="task", kept=True)
    spec = run_spec(run)
    assert spec.kept and spec.memory == 2
    policy = CheckpointPolicy(run / "pretrained_model")
    n = policy.policy.config.input_features["observation.environment_state"].shape[0]
    env = spec.wrap(gym.make(ENV, **spec.env_kwargs()))
    obs, _ = env.reset(seed=1_000_000)
    assert n == 3 * obs["task_state"].size + obs["kept"].size
    assert policy(obs).shape == (spec.t_pred, 7)
    with pytest.raises(ValueError, match="kept"):
        policy({k: v for k, v in obs.items() if k != "kept"})
    env.close()
    assert evaluate(run, episodes=1, progress=False).success.n == 1
    plain = tmp_path / "plain"
    train(data, "EC2C", plain, steps=2, progress=False)
    assert "kept" not in json.loads((plain / "train_settings.json").read_text())
    assert not run_spec(plain).kept
    clear = tmp_path / "clear"
    record(PLUG_CLEAR, 1, clear, progress=False)
    with pytest.raises(TrainError, match="keeps nothing"):
        train(clear, "E2C", tmp_path / "bad", steps=2, progress=False, kept=True)
    with pytest.raises(TrainError, match="obs='state'"):
        train(data, "E2C", tmp_path / "bad", steps=2, progress=False, kept=True, obs="images")
    assert not (tmp_path / "bad").exists()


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
