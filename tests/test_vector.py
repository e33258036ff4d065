"""The vector env: bit-identical to single envs, Gymnasium's autoreset, batched infos."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from readme_blocks import doc_blocks

import ec2c_gym
from ec2c_gym.envs.registry import CONVEYOR_SORT, MICROWAVE, PLUG_CLEAR, TOSS, WIPE
from ec2c_gym.envs.views import ROW_FIELDS, BatchRow
from ec2c_gym.operators import make_operator
from ec2c_gym.tasks.base import HOOK_FIELDS
from ec2c_gym.tasks.view import TaskView

IDS = sorted(ec2c_gym.REGISTRY)
LIMIT = 90  # a short time limit, so that every run crosses an autoreset
#: What a task view has (``TaskView`` is a protocol: a row and the env have it by shape).
TASK_VIEW_MEMBERS = [
    name for name, member in vars(TaskView).items() if isinstance(member, property)
]


def _assert_same(vec_obs, vec_info, i, obs, info):
    assert set(vec_obs) == set(obs)
    for key in obs:
        if key == "images":
            for camera, image in obs[key].items():
                assert np.array_equal(vec_obs[key][camera][i], image), camera
            continue
        assert np.array_equal(vec_obs[key][i], obs[key]), key
    for key in ("command", "execution", "mismatch", "tcp_wrench"):
        assert np.array_equal(vec_info[key][i], info[key]), key
    for key in ("is_success", "command_clipped", "ik_converged", "physics_unstable"):
        assert vec_info[key][i] == info[key], key
    for key, value in info["stages"].items():
        assert vec_info["stages"][key][i] == value, key


@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_equals_single_envs_through_autoreset(env_id):
    _equals_single_envs(env_id, {}, LIMIT)


@pytest.mark.parametrize("condition", ["A1", "A2"])
def test_vector_env_cameras_equal_single_envs_through_autoreset(condition):
    """Both cameras, rendered every third tick, under the modelled looks and under A2's (its
    cameras remounted each episode): every environment's images are its single env's."""
    kwargs = {
        "cameras": ("wrist", "head"),
        "image_size": (24, 32),
        "camera_every": 3,
        "visual_condition": condition,
    }
    _equals_single_envs(PLUG_CLEAR, kwargs, 40)


def _equals_single_envs(env_id, kwargs, limit):
    n = 3
    venv = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=limit,
        **kwargs,
    )  # fmt: skip
    assert venv.observation_space.contains(venv.reset(seed=7)[0])
    singles = [gym.make(env_id, max_episode_steps=limit, **kwargs) for _ in range(n)]
    ops = [make_operator(env_id) for _ in range(n)]
    vobs, vinfo = venv.reset(seed=7)
    state = []
    for i, (env, op) in enumerate(zip(singles, ops, strict=True)):
        obs, info = env.reset(seed=7 + i)
        op.reset(env, obs, info)
        _assert_same(vobs, vinfo, i, obs, info)
        state.append([obs, info, False])
    resets = 0
    for _ in range(2 * limit + 5):
        actions = np.stack([op(s[0], s[1]) for op, s in zip(ops, state, strict=True)])
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
        for i, env in enumerate(singles):
            if state[i][2]:  # next-step autoreset: this step resets env i
                obs, info = env.reset()
                ops[i].reset(env, obs, info)
                reward, term, trunc = 0.0, False, False
                resets += 1
            else:
                obs, reward, term, trunc, info = env.step(actions[i])
            _assert_same(vobs, vinfo, i, obs, info)
            assert (vrew[i], vterm[i], vtrunc[i]) == (reward, term, trunc)
            state[i] = [obs, info, term or trunc]
    assert resets >= n  # every environment went through an autoreset


def test_same_step_autoreset_reports_the_final_observation():
    venv = gym.make_vec(
        PLUG_CLEAR,
        num_envs=2,
        vectorization_mode="vector_entry_point",
        max_episode_steps=5,
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    obs, info = venv.reset(seed=0)
    first = obs["state"].copy()
    target = info["command"].copy()
    target[:, 2] -= 0.05
    for _ in range(5):
        obs, _, term, trunc, info = venv.step(target)
    assert trunc.all() and not term.any()
    assert info["_final_obs"].all()
    # The final observation is the moved arm's; the returned one is the new episode's start.
    assert not np.array_equal(info["final_obs"]["state"], obs["state"])
    # The same home pose, read by noisy encoders (another episode's noise).
    np.testing.assert_allclose(obs["state"], first, atol=3e-3)
    # The new episode started in the same step: a fresh, full window at the reset pose.
    _, _, term, trunc, _ = venv.step(info["command"])
    assert not (term | trunc).any()


def test_per_environment_options_and_reset_mask():
    venv = gym.make_vec(CONVEYOR_SORT, num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0, options={"heavy": True, "payload_mass": 0.3})
    u = venv.unwrapped
    assert [u.row_view(i).record.heavy for i in range(2)] == [True, True]
    masses = u.batch.expand("body_mass")
    body = u.task.obj_body
    assert masses[:, body].tolist() == [0.35, 0.35]
    u.reset(seed=5, options={"heavy": False, "reset_mask": np.array([False, True])})
    assert [u.row_view(i).record.heavy for i in range(2)] == [True, False]
    assert masses[:, body].tolist() == [0.35, 0.05]


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"num_envs": 0}, ValueError, "num_envs"),
        ({"num_envs": 2, "render_mode": "rgb_array"}, ValueError, "render_mode"),
        ({"num_envs": 2, "cameras": ("no_such_camera",)}, ValueError, "no camera"),
        ({"num_envs": 2, "nthread": 0}, ValueError, "nthread"),
    ],
)
def test_bad_vector_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        gym.make_vec(PLUG_CLEAR, vectorization_mode="vector_entry_point", **kwargs)


def test_bad_actions_and_seeds_are_rejected():
    venv = gym.make_vec(TOSS, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 7)))
    _, info = venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 7)))
    bad = info["command"].copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="env 1"):
        venv.step(bad)
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2, 3])


@pytest.mark.parametrize("marker", ["gym.make_vec(", "get_state"])
def test_readme_recipes_run(marker):
    (block,) = doc_blocks("python", marker)
    exec(compile(block, f"docs ({marker})", "exec"), {})


def _ramp_policy(obs, prefix=None, mask=None):
    """A deterministic chunk policy: from the current command, a slow ramp down and forward."""
    start = np.asarray(obs["command"])[-1]
    steps = np.arange(1, 31)[:, None]
    chunk = np.tile(start, (30, 1))
    chunk[:, 0] += 0.002 * steps[:, 0]
    chunk[:, 2] -= 0.001 * steps[:, 0]
    return chunk


@pytest.mark.parametrize("mode", ["sync", "inpaint", "temporal_ensemble"])
def test_vector_chunk_runner_equals_the_single_runner(mode):
    from ec2c_gym.chunking.runner import ChunkRunner
    from ec2c_gym.chunking.vector_runner import VectorChunkRunner

    seeds = [3, 1, 4, 1, 5]
    kwargs = {"mode": mode, "latency": 0.1, "seed": 7}
    single = ChunkRunner(gym.make(TOSS, max_episode_steps=70), _ramp_policy, **kwargs)
    venv = gym.make_vec(
        TOSS, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=70
    )
    vector = VectorChunkRunner(venv, _ramp_policy, **kwargs)
    for a, b in zip(single.run(seeds), vector.run(seeds), strict=True):
        assert (a.seed, a.steps, a.success, a.stages) == (b.seed, b.steps, b.success, b.stages)
        assert a.latency_ticks == b.latency_ticks
        assert a.jerk == b.jerk and a.jerk_max == b.jerk_max


class _BatchedRamp:
    """The ramp as a batched policy: one call a tick for the rows that need a chunk."""

    uses_prefix = False

    def __init__(self) -> None:
        self.calls: list[list[int]] = []
        self.started: list[int] = []

    def __call__(self, obs, prefix=None, mask=None):
        return _ramp_policy(obs)

    def reset_row(self, row):
        self.started.append(row)

    def chunk_batch(self, observations, prefixes=None, masks=None, rows=None):
        self.calls.append(list(rows))
        return np.stack([_ramp_policy(o) for o in observations])


@pytest.mark.parametrize("mode", ["sync", "inpaint"])
def test_a_batched_policy_is_called_once_a_tick_and_the_runs_equal_the_single_runner(mode):
    from ec2c_gym.chunking.runner import ChunkRunner
    from ec2c_gym.chunking.vector_runner import VectorChunkRunner

    seeds = [3, 1, 4, 1, 5, 9]
    kwargs = {"mode": mode, "latency": 0.1, "seed": 7}
    single = ChunkRunner(gym.make(TOSS, max_episode_steps=70), _ramp_policy, **kwargs)
    venv = gym.make_vec(
        TOSS, num_envs=3, vectorization_mode="vector_entry_point", max_episode_steps=70
    )
    policy = _BatchedRamp()
    vector = VectorChunkRunner(venv, policy, **kwargs)
    for a, b in zip(single.run(seeds), vector.run(seeds), strict=True):
        assert (a.seed, a.steps, a.success, a.stages) == (b.seed, b.steps, b.success, b.stages)
        assert a.latency_ticks == b.latency_ticks and a.jerk == b.jerk
        assert a == b  # every field, the switch jumps included
    assert max(len(c) for c in policy.calls) == 3  # the rows that start together share a call
    assert sorted(policy.started) == [0, 0, 1, 1, 2, 2]  # each row's noise restarts per episode


def test_vector_chunk_runner_refuses_what_it_cannot_run():
    from ec2c_gym.chunking.planner import OperatorChunkPolicy
    from ec2c_gym.chunking.vector_runner import VectorChunkRunner
    from ec2c_gym.operators import TossOperator

    venv = gym.make_vec(TOSS, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(TypeError, match="ChunkRunner"):
        VectorChunkRunner(venv, OperatorChunkPolicy(TossOperator))
    with pytest.raises(ValueError, match="latency"):
        VectorChunkRunner(venv, _ramp_policy, measure_latency=True)
    with pytest.raises(TypeError, match="vector env"):
        VectorChunkRunner(gym.make(TOSS), _ramp_policy)


@pytest.mark.parametrize("env_id", [MICROWAVE, WIPE])
def test_a_row_view_is_what_an_operator_drives_like_a_single_env(env_id):
    """A scripted operator on a row's task view sends what it sends on a single env."""
    n, seed, steps = 2, 40, 90
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point").unwrapped
    obs, info = venv.reset(seed=seed)
    single = gym.make(env_id)
    s_obs, s_info = single.reset(seed=seed + 1)
    row, u = venv.row_view(1), single.unwrapped
    assert all(hasattr(row, name) and hasattr(u, name) for name in TASK_VIEW_MEMBERS)
    assert row.np_random_seed == seed + 1 == u.np_random_seed
    assert row.task is venv.task and row.control_dt == u.control_dt
    np.testing.assert_array_equal(row.record.params, u.record.params)
    assert venv.row_episode(1).controller == single.unwrapped.episode_controller
    ops = [make_operator(env_id) for _ in range(n)]
    for i, op in enumerate(ops):
        op.reset(venv.row_view(i), venv.row_obs(obs, i), venv.row_info(info, i))
    mine = make_operator(env_id)
    mine.reset(single, s_obs, s_info)
    for _ in range(steps):
        actions = np.stack(
            [op(venv.row_obs(obs, i), venv.row_info(info, i)) for i, op in enumerate(ops)]
        )
        action = mine(s_obs, s_info)
        np.testing.assert_array_equal(actions[1], action)
        obs, _, _, _, info = venv.step(actions)
        s_obs, _, _, _, s_info = single.step(action)
    # The view follows the row: after the row's reset it reads the new episode.
    venv.reset_rows({1: seed + 7})
    assert row.np_random_seed == seed + 7
    with pytest.raises(ValueError, match="i must be"):
        venv.row_view(n)


def test_a_view_before_any_reset_says_so():
    env = gym.make(TOSS)
    with pytest.raises(RuntimeError, match="reset"):
        _ = env.unwrapped.record
    venv = gym.make_vec(TOSS, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(RuntimeError, match="reset"):
        _ = venv.unwrapped.row_view(0).record


def test_a_batch_row_declares_what_the_task_layer_reads():
    """The row's declared fields (the type checker's) are its slots, and hold the hooks' too."""
    assert tuple(BatchRow.__annotations__) == ROW_FIELDS
    assert set(HOOK_FIELDS) <= set(ROW_FIELDS)
