"""The task layer's env state, forks, per-episode settings and reset options."""

from __future__ import annotations

import itertools
import os

import gymnasium as gym
import numpy as np
import pytest

import ec2c_gym
from ec2c_gym.envs.registry import CONVEYOR_SORT, MICROWAVE, PLUG_BLIND, PLUG_CLEAR, TOSS
from ec2c_gym.operators import make_operator

IDS = sorted(ec2c_gym.REGISTRY)


@pytest.mark.parametrize("env_id", IDS)
def test_set_state_replays_bit_exactly_on_a_fork(env_id):
    env = gym.make(env_id)
    u = env.unwrapped
    obs, info = env.reset(seed=3)
    op = make_operator(env_id)
    op.reset(env, obs, info)
    for _ in range(40):
        obs, _, _, _, info = env.step(op(obs, info))
    state = u.get_state()
    actions = [op(obs, info)] * 30  # the same actions on both: the env's own state decides
    fork = u.fork()
    fork.set_state(state)
    a = [env.step(x) for x in actions]
    b = [fork.step(x) for x in actions]
    for (oa, ra, *_, ia), (ob, rb, *_, ib) in zip(a, b, strict=True):
        assert ra == rb
        for key in ("state", "task_state"):
            assert np.array_equal(oa[key], ob[key])
        assert np.array_equal(ia["tcp_wrench"], ib["tcp_wrench"])
        assert ia["stages"] == ib["stages"]
    # Restoring the same env rewinds it.
    u.set_state(state)
    c = [u.step(x) for x in actions]
    assert all(np.array_equal(x[0]["state"], y[0]["state"]) for x, y in zip(a, c, strict=True))


def test_set_state_rejects_another_task():
    plug = gym.make(PLUG_CLEAR).unwrapped
    toss = gym.make(TOSS).unwrapped
    plug.reset(seed=0)
    toss.reset(seed=0)
    with pytest.raises(ValueError, match="another task"):
        plug.set_state(toss.get_state())
    with pytest.raises(TypeError, match="EnvState"):
        plug.set_state({"qpos": 0})


def test_task_state_noise_does_not_depend_on_how_often_it_is_read():
    env = gym.make(PLUG_CLEAR)
    u = env.unwrapped
    _, info = env.reset(seed=1)
    u.last_step()
    u.evaluate()
    first = env.step(info["command"])[0]["task_state"]
    env.reset(seed=1)
    again = env.step(info["command"])[0]["task_state"]
    assert np.array_equal(first, again)


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"hevy": True}, ValueError, "unknown reset option.*hevy.*known"),
        (["heavy"], TypeError, "options must be a dict"),
        ("heavy", TypeError, "options must be a dict"),
        ({"heavy": "yes"}, ValueError, "heavy"),
        ({"payload_mass": 3.0}, ValueError, "payload_mass"),
        ({"gain_scale": "x"}, TypeError, "gain_scale"),
    ],
)
def test_bad_reset_options_are_rejected(options, error, match):
    env = gym.make(CONVEYOR_SORT)
    with pytest.raises(error, match=match):
        env.reset(seed=0, options=options)


def test_payload_per_reset_from_nominal_never_compounding():
    env = gym.make(PLUG_CLEAR)
    u = env.unwrapped
    body = u.arms[0].payload_body
    inertia = {}
    for mass in (0.5, 0.2, 0.5, 0.0):
        env.reset(seed=0, options={"payload_mass": mass})
        assert u.episode_controller.payload_mass == mass
        assert u.model.body_mass[body] == pytest.approx(max(mass, 1e-6))
        inertia.setdefault(mass, u.model.body_inertia[body].copy())
        assert np.array_equal(u.model.body_inertia[body], inertia[mass])
    np.testing.assert_allclose(inertia[0.5], 0.4 * 0.5 * 0.02**2)
    # Without options the env's own setting returns.
    env.reset(seed=0)
    assert u.episode_controller == u.controller


def test_payload_sags_more_and_can_be_swapped_mid_episode():
    env = gym.make(PLUG_CLEAR)
    u = env.unwrapped

    def sag(steps=90):
        _, info = env.reset(seed=0)
        for _ in range(steps):
            _, _, _, _, info = env.step(info["command"])
        return info["mismatch"][2]

    light = sag()
    _, info = env.reset(seed=0)
    hold = info["command"]
    for _ in range(90):
        env.step(hold)
    u.set_payload(0.5)
    for _ in range(90):
        _, _, _, _, info = env.step(hold)
    assert info["mismatch"][2] > light + 0.002  # the wrist sinks by millimetres
    assert u.episode_controller.payload_mass == 0.5
    with pytest.raises(ValueError, match="payload_mass"):
        u.set_payload(-1.0)


def test_payload_range_is_drawn_per_episode_without_moving_the_scene():
    fixed = gym.make(PLUG_CLEAR)
    ranged = gym.make(PLUG_CLEAR, payload_range=(0.1, 0.6))
    u = ranged.unwrapped
    masses = []
    for seed in range(8):
        a, _ = fixed.reset(seed=seed)
        b, _ = ranged.reset(seed=seed)
        masses.append(u.episode_controller.payload_mass)
        # The payload is drawn after the scene: same socket, plug and noise.
        assert np.array_equal(a["task_state"], b["task_state"])
    assert len(set(masses)) == 8 and all(0.1 <= m <= 0.6 for m in masses)
    with pytest.raises(ValueError, match="payload_range"):
        gym.make(PLUG_CLEAR, payload_range=(0.5, 0.1))


def test_cameras_render_every_kth_tick_and_repeat_in_between():
    env = gym.make(PLUG_BLIND, cameras=("wrist",), image_size=(32, 32), camera_every=3)
    u = env.unwrapped
    calls = []
    render = u._render_camera_image

    def counting(camera, size, *where):
        calls.append(u._tick)
        return render(camera, size, *where)

    u._render_camera_image = counting
    obs, info = env.reset(seed=0)
    frames = [obs["images"]["wrist"]]
    target = info["command"].copy()
    target[2] -= 0.05
    for _ in range(6):
        obs, *_ = env.step(target)
        frames.append(obs["images"]["wrist"])
    assert calls == [0, 3, 6]
    assert np.array_equal(frames[1], frames[0]) and np.array_equal(frames[2], frames[0])
    assert not np.array_equal(frames[3], frames[0])  # the arm moved: a new frame
    with pytest.raises(ValueError, match="camera_every"):
        gym.make(PLUG_BLIND, camera_every=0)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"cameras": "wrist"}, TypeError, "cameras"),
        ({"task_state": "no"}, TypeError, "task_state"),
        ({"render_size": (0, 0)}, ValueError, "render_size"),
        ({"render_size": (-5, 10)}, ValueError, "render_size"),
        ({"image_size": (10**6, 8)}, ValueError, "image_size"),
        ({"history_stride": 0}, ValueError, "history_stride"),
        ({"history_stride": 2.5}, TypeError, "history_stride"),
    ],
)
def test_nonsense_keywords_are_rejected(kwargs, error, match):
    with pytest.raises(error, match=match):
        gym.make(PLUG_CLEAR, **kwargs)


def test_numpy_scalars_are_accepted_for_numeric_keywords():
    env = gym.make(
        CONVEYOR_SORT,
        gain_scale=np.float32(1.0),
        command_delay=np.float64(0.03),
        obs_history=np.int64(2),
        conveyor_speed=np.float32(0.05),
    )
    assert env.unwrapped.controller.gain_scale == 1.0
    assert env.unwrapped.obs_config.obs_history == 2


def test_operator_copy_shares_the_view_and_nothing_else():
    env = gym.make(MICROWAVE)
    obs, info = env.reset(seed=0)
    op = make_operator(MICROWAVE)
    op.reset(env, obs, info)
    for _ in range(30):
        obs, _, _, _, info = env.step(op(obs, info))
    twin = op.copy()
    assert twin.view is op.view and twin.task is op.task
    before = {k: v.copy() for k, v in op.cmd.items()}
    twin.set_command(np.zeros(14))
    assert all(np.array_equal(op.cmd[k], before[k]) for k in before)
    assert np.array_equal(twin.cmd["right"], np.zeros(7))
    # From the same state, the copy commands what the original would.
    op2 = op.copy()
    assert np.array_equal(op(obs, info), op2(obs, info))


def test_run_episode_sees_every_transition_and_accumulates_stages():
    from ec2c_gym.envs.episode import run_episode

    env = gym.make(CONVEYOR_SORT)
    seen = []
    out = run_episode(
        env,
        make_operator(CONVEYOR_SORT),
        0,
        options={"heavy": True},
        on_step=lambda o, i, a, no, ni: seen.append((i["command"], ni["command"])),
    )
    assert len(seen) == out.steps and out.success and out.terminated
    assert out.stages == {"grasped": True, "placed": True, "sorted": True}
    # Each transition starts where the previous one ended.
    assert all(np.array_equal(a[1], b[0]) for a, b in itertools.pairwise(seen))
    assert env.unwrapped.record.heavy


def test_strided_history_rows_are_stride_ticks_apart_and_start_padded():
    env = gym.make(CONVEYOR_SORT, obs_history=3, history_stride=3)
    obs, info = env.reset(seed=0)
    executions = [info["execution"]]
    assert np.array_equal(obs["execution"], np.stack(executions * 3))  # padded with the reset
    for t in range(10):
        obs, _, _, _, info = env.step(info["command"] + 0.001 * t)
        executions.append(info["execution"])
    assert np.array_equal(obs["execution"], np.stack([executions[k] for k in (4, 7, 10)]))


def test_encoders_quantise_and_add_noise_to_the_arm_joints_only():
    from ec2c_gym import _core

    # The Rust stack reads the encoders: numpy's round(q / step) * step + noise, bit for bit.
    env = gym.make(PLUG_CLEAR).unwrapped
    env.reset(seed=0)
    stack, exact = env.get_state().stack, env.get_state().stack
    exact.set_encoder_resolution(0.0)
    qpos = env.data.qpos.copy()
    joints = np.array(env.scene.qpos_layout[0])
    qpos[joints] += np.linspace(-0.3, 0.3, 6)
    noise = np.linspace(-1e-3, 1e-3, 6)
    measured = qpos.copy()
    measured[joints] = np.round(qpos[joints] / stack.encoder_resolution) * stack.encoder_resolution
    measured[joints] += noise
    stack.reset_qpos(qpos, noise)
    exact.reset_qpos(measured)
    assert np.array_equal(stack.current()["execution_now"], exact.current()["execution_now"])
    batch = _core.ArmStackBatch(stack, 2)
    with pytest.raises(_core.ShapeError, match="noise"):
        batch.observe_qpos(np.tile(qpos, (2, 1)), np.zeros((2, 5)))

    noisy = gym.make(PLUG_CLEAR)
    exact = gym.make(PLUG_CLEAR, encoder_resolution=0.0, encoder_noise=0.0)
    _, a = noisy.reset(seed=3)
    _, b = exact.reset(seed=3)
    diff = []
    for _ in range(60):
        _, _, _, _, a = noisy.step(a["command"])
        _, _, _, _, b = exact.step(b["command"])
        diff.append(a["execution"][:3] - b["execution"][:3])
    # The encoders change what is read; the motion (through the IK's warm start) barely.
    np.testing.assert_allclose(a["tcp_position"], b["tcp_position"], atol=1e-3)
    err = np.abs(np.array(diff))
    assert 1e-5 < err.mean() < 5e-4  # a few tenths of a millimetre at the TCP
    with pytest.raises(ValueError, match="encoder_noise"):
        gym.make(PLUG_CLEAR, encoder_noise=-1.0)


def test_a_worker_renders_on_its_own_thread_unless_told_otherwise(monkeypatch):
    from ec2c_gym.cluster import one_thread

    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    one_thread()
    assert os.environ["LP_NUM_THREADS"] == "0"  # llvmpipe without its worker threads
    monkeypatch.setenv("LP_NUM_THREADS", "4")
    one_thread()
    assert os.environ["LP_NUM_THREADS"] == "4"  # a user's own setting is kept
