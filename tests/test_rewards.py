"""The reward terms (v3): weighed once, summing to the reward, documented, reached by a demo."""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest
from readme_blocks import DOCS

import ec2c_gym
from ec2c_gym.envs.registry import CONVEYOR_SORT, PLUG_CLEAR, WIPE
from ec2c_gym.operators import make_operator

IDS = list(ec2c_gym.REGISTRY)


def _terms(info):
    return {k[len("reward_") :]: v for k, v in info.items() if k.startswith("reward_")}


@pytest.mark.parametrize("env_id", IDS)
def test_weighted_terms_sum_to_the_reward_and_every_term_is_reached_by_the_operator(env_id):
    env = gym.make(env_id)
    weights = env.unwrapped.task.reward_weights
    operator = make_operator(env_id)
    obs, info = env.reset(seed=3)
    operator.reset(env, obs, info)
    assert list(_terms(info)) == list(weights)
    reached = dict.fromkeys(weights, False)
    rewards = []
    while True:
        obs, reward, terminated, truncated, info = env.step(operator(obs, info))
        terms = _terms(info)
        assert math.isclose(sum(terms.values()), reward, rel_tol=0, abs_tol=1e-12)
        for k, v in terms.items():
            reached[k] |= v != 0.0
        rewards.append(reward)
        if terminated or truncated:
            break
    assert info["is_success"], env_id
    # A successful demonstration passes through every stage the reward pays for.
    assert all(reached.values()), {k: v for k, v in reached.items() if not v}
    # The signal starts at the first step: no plateau of a constant reward before contact.
    assert len(set(np.round(rewards[:30], 9))) > 10


@pytest.mark.parametrize("env_id", [PLUG_CLEAR, WIPE])
def test_reward_weights_scale_their_terms_and_sparse_keeps_success(env_id):
    base = gym.make(env_id)
    names = list(base.unwrapped.task.reward_weights)
    heavier = gym.make(env_id, reward_weights={names[0]: 3.0})
    sparse = gym.make(env_id, sparse_reward=True)
    infos = []
    for env in (base, heavier, sparse):
        _, info = env.reset(seed=1)
        infos.append(env.step(info["command"]))
    (_, r0, *_, i0), (_, r1, *_, i1), (_, r2, *_, i2) = infos
    first = f"reward_{names[0]}"
    assert i0[first] != 0.0
    assert i1[first] == pytest.approx(
        3.0 * i0[first] / base.unwrapped.task.reward_weights[names[0]]
    )
    assert r1 - i1[first] == pytest.approx(r0 - i0[first])
    assert r2 == 0.0 and all(v == 0.0 for v in _terms(i2).values())


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"reward_weights": {"teleport": 1.0}}, ValueError, "unknown reward terms"),
        ({"reward_weights": [("reach", 1.0)]}, TypeError, "must be a dict"),
        ({"reward_weights": {"reach": "high"}}, TypeError, r"reward_weights\['reach'\]"),
        ({"reward_weights": {"reach": math.inf}}, ValueError, "finite"),
        ({"reward_weights": {"reach": 1.0}, "sparse_reward": True}, ValueError, "not both"),
        ({"sparse_reward": 1}, TypeError, "sparse_reward"),
    ],
)
def test_bad_reward_settings_raise(kwargs, error, match):
    with pytest.raises(error, match=match):
        gym.make(PLUG_CLEAR, **kwargs)


def _doc_table(doc: str) -> dict[str, float]:
    section = doc[doc.index("## Rewards") : doc.index("## Starting State")]
    rows = re.findall(r"^\s{4}([a-z_]+)\s+(-?\d+(?:\.\d+)?)\s{2,}\S", section, re.MULTILINE)
    return {term: float(w) for term, w in rows}


@pytest.mark.parametrize("env_id", IDS)
def test_docstring_and_readme_tables_list_the_terms_and_default_weights(env_id):
    cls = ec2c_gym.REGISTRY[env_id].env_class
    weights = cls.task_class.reward_weights
    assert _doc_table(cls.__doc__) == weights
    readme = (DOCS / "envs.md").read_text()
    name = re.fullmatch(r"EC2C-(\w+)-v\d+", env_id).group(1)
    name = {"PlugBlind": "PlugClear"}.get(name, name)  # one table for both plug tasks
    block = readme[readme.index(f"**{name}** rewards") :]
    block = block[: block.index("\n\n", block.index("|---"))]
    rows = re.findall(r"^\| `([a-z_]+)` \| (-?\d+(?:\.\d+)?) \|", block, re.MULTILINE)
    assert {t: float(w) for t, w in rows} == weights


def test_vector_env_reward_terms_equal_the_single_env():
    n, steps = 3, 40
    venv = gym.make_vec(CONVEYOR_SORT, num_envs=n, vectorization_mode="vector_entry_point")
    envs = [gym.make(CONVEYOR_SORT) for _ in range(n)]
    venv.reset(seed=5)
    infos = [env.reset(seed=5 + i)[1] for i, env in enumerate(envs)]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        actions = np.stack([info["command"] for info in infos])
        actions[:, :3] += rng.normal(0.0, 0.005, (n, 3))
        _, vrew, *_, vinfo = venv.step(actions)
        for i, env in enumerate(envs):
            _, reward, *_, infos[i] = env.step(actions[i])
            assert vrew[i] == reward
            for key, value in _terms(infos[i]).items():
                assert vinfo[f"reward_{key}"][i] == value


def test_closed_fingers_pressing_on_the_plug_earn_no_grasp():
    # An RL policy found this: both touch sensors read contact when the closed fingertips press
    # on the plug's top, so a grasp term on touch alone paid for pushing down.
    env = gym.make(PLUG_CLEAR)
    u = env.unwrapped
    _, info = env.reset(seed=0)
    plug = u.data.xpos[u.task.plug_body].copy()
    cmd = info["command"].copy()
    cmd[:3], cmd[6] = (plug[0], plug[1], plug[2] + 0.05), 0.0
    touching = 0
    for t in range(240):
        if t > 60:
            cmd[2] = max(plug[2] - 0.03, cmd[2] - 0.001)
        _, _, _, _, info = env.step(cmd)
        if (u.data.sensordata[u.task.touch] > 0).all():
            touching += 1
            assert info["reward_grasp"] == 0.0 and info["reward_lift"] == 0.0
    assert touching > 50
