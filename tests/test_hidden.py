"""Hidden contact variation: drawn last, scaled by ``contact_variation``, written from nominal
values, kept by the env's state and the vector env's rows, absent from the observation."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ec2c_gym
from ec2c_gym.envs.registry import MICROWAVE, PLUG_CLEAR, TOSS, WIPE
from ec2c_gym.robot.arm import DCMOTOR_KP
from ec2c_gym.tasks.hidden import ARM_HIDDEN, MODEL_FIELDS, Hidden, markdown_table

IDS = list(ec2c_gym.REGISTRY)
_DOCS = Path(__file__).parents[1] / "docs" / "hidden.md"


def _fields(model) -> dict[str, np.ndarray]:
    names = (*MODEL_FIELDS, "body_mass", "body_inertia", "actuator_gainprm", "body_gravcomp")
    return {name: getattr(model, name).copy() for name in names}


@pytest.mark.parametrize("env_id", IDS)
def test_variation_changes_the_physics_but_not_the_scene_or_its_observation(env_id):
    nominal = gym.make(env_id, contact_variation=0).unwrapped
    varied = gym.make(env_id).unwrapped
    obs0, _ = nominal.reset(seed=5)
    obs1, _ = varied.reset(seed=5)
    # Drawn after everything else: the same scene and the same observation noise.
    for key in obs0:
        np.testing.assert_array_equal(obs0[key], obs1[key])
    assert set(nominal.hidden_params.values()) == {0.0}
    assert all(v != 0.0 for v in varied.hidden_params.values())
    before, after = _fields(nominal.model), _fields(varied.model)
    assert any(not np.array_equal(before[k], after[k]) for k in before)
    action = nominal.action_space.sample() * 0 + obs0["command"][-1]
    for _ in range(60):
        o0, *_ = nominal.step(action)
        o1, *_ = varied.step(action)
    assert not np.array_equal(o0["execution"], o1["execution"])


@pytest.mark.parametrize("env_id", IDS)
def test_every_draw_lies_in_its_range_scaled_by_the_variation(env_id):
    envs = {s: gym.make(env_id, contact_variation=s).unwrapped for s in (0.5, 1.0, 2.0)}
    task = envs[1.0].task
    n_arms = envs[1.0].n_arms
    params = list(task.hidden) + [p for _ in range(n_arms) for p in ARM_HIDDEN]
    for seed in range(20):
        draws = {}
        for s, env in envs.items():
            env.reset(seed=seed)
            draws[s] = np.array(list(env.hidden_params.values()))
        # The same seed draws the same u at every variation: the sweep compares like with like.
        np.testing.assert_allclose(draws[0.5], 0.5 * draws[1.0], rtol=1e-12)
        np.testing.assert_allclose(draws[2.0], 2.0 * draws[1.0], rtol=1e-12)
        for p, x in zip(params, draws[1.0], strict=True):
            assert p.low <= x <= p.high, p.name


def test_the_model_is_written_from_nominal_values_and_restored_by_the_state():
    env = gym.make(WIPE).unwrapped
    env.reset(seed=1)
    first, state = _fields(env.model), env.get_state()
    for seed in (2, 3):
        env.reset(seed=seed)
    env.reset(seed=1)
    for name, value in _fields(env.model).items():
        np.testing.assert_array_equal(value, first[name], err_msg=name)
    env.reset(seed=2)
    fork = env.fork()
    for target in (env, fork):
        target.set_state(state)
        for name, value in _fields(target.model).items():
            np.testing.assert_array_equal(value, first[name], err_msg=name)
    # The pad's face moved by the drawn offset; its softness scaled the time constant.
    x = env.hidden_params
    pad = env.model.geom("wiper_pad").id
    nominal = gym.make(WIPE, contact_variation=0).unwrapped.model
    assert env.model.geom_pos[pad, 2] == pytest.approx(nominal.geom_pos[pad, 2] + x["pad_drop"])
    assert env.model.geom_solref[pad, 0] == pytest.approx(
        nominal.geom_solref[pad, 0] * (1 + x["pad_softness"])
    )


def test_each_arm_draws_its_own_servo():
    env = gym.make(MICROWAVE, gravcomp_scale=0.97, contact_variation=2).unwrapped
    for seed in range(10):
        env.reset(seed=seed)
        x = env.hidden_params
        for arm in env.arms:
            gain = 1 + x[f"{arm.prefix}servo_gain"]
            kp = env.model.actuator_gainprm[arm.arm_actuators, DCMOTOR_KP]
            np.testing.assert_allclose(kp, arm.nominal_kp * gain, rtol=1e-12)
            grav = min(max(0.97 + x[f"{arm.prefix}gravcomp"], 0.0), 1.0)
            np.testing.assert_allclose(env.model.body_gravcomp[arm.compensated_bodies], grav)
    assert x["left/servo_gain"] != x["right/servo_gain"]


def test_a_stiffer_or_better_compensated_servo_sags_less():
    env = gym.make(PLUG_CLEAR, contact_variation=2).unwrapped
    draws, sags = [], []
    for seed in range(16):
        obs, _ = env.reset(seed=seed)
        hold = obs["command"][-1].copy()
        for _ in range(90):
            obs, *_ = env.step(hold)
        x = env.hidden_params
        draws.append([1.0, x["servo_gain"], x["gravcomp"]])
        sags.append(obs["command"][-1][2] - obs["execution"][-1][2])
    a, y = np.array(draws), np.array(sags)
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    # The holding sag (about 1 mm) falls with the gain and with the compensated weight, and
    # the two explain it.
    assert coef[1] < 0 and coef[2] < 0
    assert np.std(y - a @ coef) < 0.3 * np.std(y)


def test_a_reset_option_sets_one_episodes_variation():
    env = gym.make(TOSS).unwrapped
    env.reset(seed=3, options={"contact_variation": 0})
    assert set(env.hidden_params.values()) == {0.0}
    env.reset(seed=3, options={"contact_variation": 2})
    doubled = env.hidden_params
    env.reset(seed=3)
    assert doubled == {k: 2 * v for k, v in env.hidden_params.items()}
    assert "contact_variation" in env.reset_options


@pytest.mark.parametrize("value", [-0.1, 2.5, float("nan")])
def test_a_variation_out_of_range_is_a_value_error(value):
    with pytest.raises(ValueError, match="contact_variation"):
        gym.make(WIPE, contact_variation=value)
    env = gym.make(WIPE)
    with pytest.raises(ValueError, match="contact_variation"):
        env.reset(seed=0, options={"contact_variation": value})


@pytest.mark.parametrize("value", ["1", True, None])
def test_a_variation_that_is_no_number_is_a_type_error(value):
    with pytest.raises(TypeError, match="contact_variation"):
        gym.make(WIPE, contact_variation=value)


def test_a_parameter_naming_what_variation_cannot_write_is_refused():
    with pytest.raises(ValueError, match="not a field"):
        Hidden("x", "geom_rgba", ("g",), "scale", -0.1, 0.1)
    with pytest.raises(ValueError, match="above high"):
        Hidden("x", "geom_friction", ("g",), "scale", 0.1, -0.1)


def test_the_vector_env_rows_run_their_own_hidden_physics():
    venv = gym.make_vec(WIPE, num_envs=3, vectorization_mode="vector_entry_point")
    venv.reset(seed=10)
    single = gym.make(WIPE).unwrapped
    friction = venv.unwrapped.batch.expanded("geom_friction")
    assert friction is not None
    for i in range(3):
        single.reset(seed=10 + i)
        np.testing.assert_array_equal(friction[i], single.model.geom_friction)
        assert venv.unwrapped.row_episode(i).hidden == single.episode_hidden


def test_the_docs_hold_every_tasks_ranges_and_the_envs_say_them():
    text = _DOCS.read_text()
    assert markdown_table(ARM_HIDDEN) in text
    for env_id in IDS:
        env_class = ec2c_gym.REGISTRY[env_id].env_class
        assert markdown_table(env_class.task_class.hidden) in text, env_id
        assert "## Hidden Variation" in env_class.__doc__
        for p in env_class.task_class.hidden:
            assert f"``{p.name}``" in env_class.__doc__


def test_the_docs_recipe_runs_as_written():
    from readme_blocks import doc_blocks

    (block,) = doc_blocks("python", "print(env.unwrapped.hidden_params)")
    exec(compile(block, "docs/hidden.md", "exec"), {})


def test_a_draw_of_felt_values_sets_those_and_leaves_the_rest_nominal():
    env = gym.make(WIPE)
    hidden = env.unwrapped.scene.hidden
    assert hidden.draw_of({}) is None
    values = hidden.as_dict(hidden.draw_of({"pad_drop": 0.002}))
    assert values.pop("pad_drop") == 0.002 and not any(values.values())
    with pytest.raises(ValueError, match="no hidden parameter 'pad_size'"):
        hidden.draw_of({"pad_size": 0.01})
    with pytest.raises(ValueError, match="finite"):
        hidden.draw_of({"pad_drop": float("nan")})
