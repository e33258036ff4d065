"""The human-like operator model: validated, seeded, recorded; exact delay; success kept."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import ec2c_gym  # noqa: F401
from ec2c_gym.envs.registry import PLUG_CLEAR, TOSS
from ec2c_gym.operators import make_operator, rollout
from ec2c_gym.operators.human import HumanModelConfig, HumanOperator, make_human_operator
from ec2c_gym.robot.config import CONTROL_DT_S

OFF = {
    "delay_range_s": (0.0, 0.0),
    "speed_factor_range": (1.0, 1.0),
    "smoothing_range_s": (0.0, 0.0),
    "path_noise_m": 0.0,
    "perturb_prob": 0.0,
}


@pytest.mark.parametrize(
    "kwargs",
    [
        {"delay_range_s": (0.2, 0.1)},
        {"delay_range_s": (-0.1, 0.1)},
        {"speed_factor_range": (0.0, 1.0)},
        {"perturb_prob": 1.5},
        {"path_noise_m": float("nan")},
        {"perturb_push_s": 0.0},
        {"smoothing_range_s": (0.1,)},
    ],
)
def test_config_rejects_bad_values(kwargs):
    with pytest.raises((ValueError, TypeError)):
        HumanModelConfig(**kwargs)


def test_params_are_seeded_in_range_and_recorded():
    env = gym.make(PLUG_CLEAR)
    op = make_human_operator(PLUG_CLEAR)
    records = []
    for seed in (3, 3, 4):
        obs, info = env.reset(seed=seed)
        op.reset(env, obs, info)
        records.append(op.episode_params())
    assert records[0] == records[1]
    assert records[0]["episode"] != records[2]["episode"]
    p = records[0]["episode"]
    cfg = HumanModelConfig()
    assert p["seed"] == 3
    assert cfg.delay_range_s[0] - 1e-9 <= p["delay_s"] <= cfg.delay_range_s[1] + 1e-9
    assert p["delay_s"] == pytest.approx(p["delay_ticks"] * CONTROL_DT_S)
    assert cfg.speed_factor_range[0] <= p["speed_factor"] <= cfg.speed_factor_range[1]
    assert cfg.smoothing_range_s[0] <= p["smoothing_s"] <= cfg.smoothing_range_s[1]
    assert records[0]["config"]["perturb_prob"] == cfg.perturb_prob
    json.dumps(records[0])  # goes into the dataset's episode metadata as is


def test_model_does_not_change_the_scene():
    env_a, env_b = gym.make(PLUG_CLEAR), gym.make(PLUG_CLEAR)
    obs_a, info_a = env_a.reset(seed=5)
    make_human_operator(PLUG_CLEAR).reset(env_a, obs_a, info_a)
    obs_b, _ = env_b.reset(seed=5)
    np.testing.assert_array_equal(obs_a["task_state"], obs_b["task_state"])


def test_delay_shifts_the_plan_by_exactly_its_ticks():
    """With only the delay on, the command at tick t is the bare operator's at t - k."""
    cfg = HumanModelConfig(**{**OFF, "delay_range_s": (0.15, 0.15)})
    k = round(0.15 / CONTROL_DT_S)
    env_h, env_b = gym.make(PLUG_CLEAR), gym.make(PLUG_CLEAR)
    human = HumanOperator(make_operator(PLUG_CLEAR), cfg)
    bare = make_operator(PLUG_CLEAR)
    obs_h, info_h = env_h.reset(seed=1)
    obs_b, info_b = env_b.reset(seed=1)
    human.reset(env_h, obs_h, info_h)
    bare.reset(env_b, obs_b, info_b)
    assert human.params.delay_ticks == k
    home = info_h["command"].copy()
    out_h, out_b = [], []
    for _ in range(30):  # the approach: the plan depends only on the (static) plug position
        a_h, a_b = human(obs_h, info_h), bare(obs_b, info_b)
        out_h.append(a_h)
        out_b.append(a_b)
        obs_h, _, _, _, info_h = env_h.step(a_h)
        obs_b, _, _, _, info_b = env_b.step(a_b)
    for t in range(k):
        np.testing.assert_array_equal(out_h[t], home)  # the reset command while "reacting"
    for t in range(k, 30):
        np.testing.assert_allclose(out_h[t], out_b[t - k], atol=1e-12)


def test_perturbation_happens_is_recorded_and_recovered():
    cfg = HumanModelConfig(**{**OFF, "perturb_prob": 1.0, "perturb_after_range_s": (0.2, 0.2)})
    env = gym.make(PLUG_CLEAR)
    op = HumanOperator(make_operator(PLUG_CLEAR), cfg)
    ep = rollout(env, op, seed=2)
    params = op.episode_params()
    assert params["episode"]["perturb"] is True
    tick = params["perturbed_tick"]
    assert tick == round(0.2 / CONTROL_DT_S)
    cmd = np.array(ep.actions)
    # The supervisor's push moves the command off the plan by the drawn magnitude...
    push = op._push_ticks + params["episode"]["delay_ticks"]
    offset = np.linalg.norm(cmd[tick + push - 1, :2] - cmd[tick - 1, :2])
    assert offset == pytest.approx(params["episode"]["perturb_magnitude_m"], rel=0.05)
    # ...and the operator brings it back to the paused plan before going on.
    end = op._perturb_end
    np.testing.assert_allclose(cmd[end - 1, :3], cmd[tick - 1, :3], atol=1e-9)
    assert ep.success


@pytest.mark.slow
def test_success_rate_stays_within_tolerance():
    """Small-sample check (10 seeds; tolerance 2 episodes = 20 points, for the sample size).

    The 10-point criterion is measured on 50 seeds per task by ``tools/operator_success.py``
    (``docs/results/operator_success.txt``).
    """
    env = gym.make(PLUG_CLEAR)
    bare, human = make_operator(PLUG_CLEAR), make_human_operator(PLUG_CLEAR)
    n = 10
    s_bare = sum(rollout(env, bare, s, record=False).success for s in range(n))
    s_human = sum(rollout(env, human, s, record=False).success for s in range(n))
    assert s_human >= s_bare - 2


def test_a_told_hold_reaches_the_inner_operator_less_the_delay():
    """The inner plan meets the hold delay_ticks later: told the planner's count at every tick
    (``period - t % period``), the inner operator hears at t what the planner says at t + k,
    behind an observation-only operator too (as the ceilings compose them); before reset (no
    delay yet) as told; None clears it; a bad count raises as the scripted operator's does."""
    from ec2c_gym.operators.observed import ObservationOnly

    cfg = HumanModelConfig(**{**OFF, "delay_range_s": (0.15, 0.15)})
    k = round(0.15 / CONTROL_DT_S)
    env = gym.make(TOSS)
    for observed in (False, True):
        human = HumanOperator(make_operator(TOSS), cfg)
        told = ObservationOnly(human) if observed else human
        told.tell_pause(12, 15)
        assert (human.ticks_to_pause, human.inner.ticks_to_pause) == (12, 12)
        obs, info = env.reset(seed=1)
        told.reset(env, obs, info)
        human = told.inner if observed else told  # ObservationOnly copies what it wraps
        assert human.params.delay_ticks == k
        for period in (3, 15, 45):
            count = [period - t % period for t in range(3 * period + k)]
            for t in range(3 * period):
                told.tell_pause(count[t], period)
                assert human.ticks_to_pause == count[t]
                assert (human.inner.ticks_to_pause, human.inner.pause_period) == (
                    count[t + k],
                    period,
                )
        told.tell_pause(None)
        assert human.ticks_to_pause is None and human.inner.ticks_to_pause is None
        with pytest.raises(ValueError, match="must be <= period"):
            told.tell_pause(16, 15)
    env.close()
