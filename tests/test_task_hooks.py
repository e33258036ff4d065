"""The compiled task hooks (``_core.TaskHooks``) and the task records they work on."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym import _core
from ec2c_gym.envs.registry import MICROWAVE, PLUG_CLEAR, REGISTRY, WIPE
from ec2c_gym.tasks.base import arms_config, hook_fields


def _plug():
    env = gym.make(PLUG_CLEAR)
    env.reset(seed=0)
    return env.unwrapped


def test_config_errors_name_the_key():
    u = _plug()
    task = u.task
    config = {**arms_config(u.arms), **task.view.hooks_config(u.model), **task.hooks_config()}
    _core.TaskHooks("plug", config)
    # The view is checked in the core too: a bad letter, a split group, a camera not named.
    kinds = list(config["view_kinds"])
    with pytest.raises(_core.CoreError, match=r"view_kinds\[10\]"):
        _core.TaskHooks("plug", {**config, "view_kinds": [*kinds[:10], ord("w"), *kinds[11:]]})
    with pytest.raises(_core.CoreError, match=r"entries 7\.\.10"):
        bad = [*kinds[:9], ord("z"), ord("z"), *kinds[11:]]
        _core.TaskHooks("plug", {**config, "view_kinds": bad})
    with pytest.raises(_core.CoreError, match="hand groups"):
        _core.TaskHooks("plug", {**config, "view_kinds": [*kinds[:10], *kinds[11:], kinds[10]]})
    with pytest.raises(_core.CoreError, match="view_slots"):
        _core.TaskHooks("plug", {**config, "view_slots": [1] * 14})
    with pytest.raises(_core.ShapeError, match="view_slots"):
        _core.TaskHooks("plug", {**config, "view_slots": [0] * 10})
    missing = {k: v for k, v in config.items() if k != "insert_depth"}
    with pytest.raises(_core.CoreError, match="insert_depth"):
        _core.TaskHooks("plug", missing)
    with pytest.raises(_core.CoreError, match=r"unknown key .insert_dept."):
        _core.TaskHooks("plug", {**config, "insert_dept": 0.01})
    with pytest.raises(_core.CoreError, match="whole numbers"):
        _core.TaskHooks("plug", {**config, "plug_body": 2.5})
    with pytest.raises(_core.NonFiniteError):
        _core.TaskHooks("plug", {**config, "rest_z": float("nan")})
    with pytest.raises(TypeError, match="rest_z"):
        _core.TaskHooks("plug", {**config, "rest_z": "high"})
    with pytest.raises(_core.CoreError, match="unknown task kind"):
        _core.TaskHooks("plugs", config)


def test_hooks_pickle_to_equal_hooks():
    u = _plug()
    again = pickle.loads(pickle.dumps(u.task.hooks))
    assert again.kind == "plug" and again.layout() == u.task.hooks.layout()
    record = u.record.copy()
    ev = u.task.evaluate(u.data, record)
    u.task.hooks = again
    assert u.task.evaluate(u.data, record) == ev


def test_tick_rejects_bad_input_and_changes_nothing():
    u = _plug()
    task, record = u.task, u.record
    live = record.live.copy()
    fields = hook_fields(u.data)
    noise = np.zeros((1, 1, task.task_state_dim))
    ticks = np.zeros(1, dtype=np.int64)
    calibration = np.zeros((1, task.hooks.n_cameras, 6))
    weights = (1.0,) * len(task.reward_weights)

    def tick(**kw):
        args = dict(
            fields=fields,
            eq_active=u.data.eq_active[None],
            params=record.params,
            live=record.live,
            ids=None,
            update=True,
            weights=weights,
            noise=noise,
            ticks=ticks,
            calibration=calibration,
        )
        args.update(kw)
        return task.hooks.tick(**args)

    with pytest.raises(_core.ShapeError, match="params"):
        tick(params=record.params[:-1])
    with pytest.raises(_core.ShapeError, match="weights"):
        tick(weights=weights[:-1])
    with pytest.raises(_core.ShapeError, match="noise"):
        tick(noise=np.zeros((1, 1, 3)))
    with pytest.raises(_core.ShapeError, match="calibration"):
        tick(calibration=np.zeros((1, task.hooks.n_cameras + 1, 6)))
    with pytest.raises(_core.ShapeError, match="cam_xmat"):
        tick(fields=(*fields[:9], fields[9][:, :1]))
    with pytest.raises(_core.ShapeError, match="site_xpos"):
        tick(fields=(*fields[:4], fields[4][:, :1], *fields[5:]))
    with pytest.raises(_core.CoreError, match="ids"):
        tick(ids=np.array([1]))
    with pytest.raises(_core.CoreError, match="ticks"):
        tick(ticks=np.array([-1]))
    with pytest.raises(TypeError, match="qpos"):
        tick(fields=(fields[0].astype(np.float32), *fields[1:]))
    assert np.array_equal(record.live, live)
    out = tick()
    assert out.reward.shape == (1,) and out.state.shape == (1, task.task_state_dim)
    assert out.reward[0] == pytest.approx(float(out.weighted[:, 0].sum()), abs=0.0)
    assert out.stages.shape == (len(task.stage_names), 1) and out.success.dtype == bool


def test_tick_takes_its_settings_by_name():
    env = gym.make(PLUG_CLEAR)
    env.reset(seed=0)
    u = env.unwrapped
    with pytest.raises(TypeError):
        u.task.hooks.tick(
            hook_fields(u.data), u.data.eq_active[None], u.record.params, u.record.live, None
        )


def test_record_fields_read_as_their_kind_and_write_through():
    env = gym.make(WIPE)
    env.reset(seed=3)
    record = env.unwrapped.record
    assert isinstance(record.n_left, int) and record.n_left == record.n_marks > 0
    assert isinstance(record.pushed, bool) and record.pushed is False
    assert record.remaining.dtype == bool and record.remaining.sum() == record.n_left
    assert record.centroid.shape == (2,)
    twin = record.copy()
    record.pushed = True
    assert record.pushed and not twin.pushed
    with pytest.raises(AttributeError, match="no field 'pushd'"):
        _ = record.pushd
    with pytest.raises(AttributeError):
        record.pushd = 1.0
    assert "n_left=" in repr(record)
    again = pickle.loads(pickle.dumps(record))
    assert np.array_equal(again.live, record.live) and again.pushed


def test_microwave_latch_is_a_mechanism_of_the_compiled_update():
    env = gym.make(MICROWAVE)
    env.reset(seed=0)
    u = env.unwrapped
    task = u.task
    assert task.latched(u.data)
    # Pressing the button to its trigger depth releases the latch on the next update.
    u.data.qpos[task.button_qpos] = 0.006
    task.update(u.data, u.record)
    assert not task.latched(u.data)
    # Opened, then pushed shut: it latches again, and that is sticky.
    u.data.qpos[task.door_qpos] = 0.6
    task.update(u.data, u.record)
    assert u.record.opened and not u.record.latched_again
    u.data.qpos[task.door_qpos] = 0.0
    task.update(u.data, u.record)
    assert task.latched(u.data) and u.record.latched_again
    assert u.evaluate().stages["close"]


def test_the_compiled_task_table_is_the_registry_s():
    """One registration point: every registered task has compiled hooks of its kind, and every
    compiled kind but the test fixture belongs to a registered task (binding then checks each
    task's stages, reward terms and task-state size against its hooks)."""
    registered = {e.env_class.task_class.kind for e in REGISTRY.values()}
    assert registered == set(_core.TaskHooks.KINDS) - {"fixture"}
    for e in REGISTRY.values():
        env = gym.make(e.id)
        hooks = env.unwrapped.task.hooks
        assert hooks.kind == e.env_class.task_class.kind
        env.close()
