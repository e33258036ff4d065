"""RL interfaces: action mappings, observation selection, the SB3 VecEnv, training runs."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="needs the rl extra")

from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import VecNormalize

from ec2c_gym import _core
from ec2c_gym.envs.registry import CONVEYOR_SORT, MICROWAVE, PLUG_CLEAR, TOSS
from ec2c_gym.rl import (
    NormalizedCommand,
    NormalizedMapping,
    ObservationSelector,
    RelativeCommand,
    RelativeMapping,
    select_observation,
)
from ec2c_gym.rl.sb3 import make_vec_env
from ec2c_gym.rl.train import RLError, train_rl
from ec2c_gym.robot.constants import GRIPPER_MAX_WIDTH_M, WORKSPACE_HIGH, WORKSPACE_LOW

pytestmark = pytest.mark.rl

POSE = np.array([0.3, -0.05, 0.2, 0.1, -0.2, 0.4, 0.03])


def _rotation(rpy):
    r, p, y = rpy
    cx, sx, cy, sy, cz, sz = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def test_relative_mapping_moves_in_the_base_frame_and_turns_in_the_tool_frame():
    m = RelativeMapping(max_translation_m=0.005, max_rotation_rad=0.03)
    a = np.array([1.0, -0.5, 0.2, 0.0, 0.0, 1.0, 0.0])
    cmd = m.command(a, POSE)
    np.testing.assert_allclose(cmd[:3], POSE[:3] + np.array([0.005, -0.0025, 0.001]), atol=1e-15)
    # A yaw action turns about the tool's own z axis: R_new = R_old Rz(0.03).
    expected = _rotation(POSE[3:6]) @ _rotation((0.0, 0.0, 0.03))
    np.testing.assert_allclose(_rotation(cmd[3:6]), expected, atol=1e-12)
    assert cmd[6] == pytest.approx(0.5 * GRIPPER_MAX_WIDTH_M)  # absolute gripper: 0 -> half open
    # Delta gripper; saturated and out-of-range actions are clipped, as is the workspace.
    d = RelativeMapping(gripper="delta", max_gripper_m=0.002)
    assert d.command(np.r_[np.zeros(6), -3.0], POSE)[6] == pytest.approx(POSE[6] - 0.002)
    edge = POSE.copy()
    edge[0] = WORKSPACE_HIGH[0]
    assert m.command(np.r_[1.0, np.zeros(6)], edge)[0] == WORKSPACE_HIGH[0]
    # A batch maps row by row.
    batch = np.random.default_rng(0).uniform(-1, 1, (5, 7))
    last = np.tile(POSE, (5, 1))
    rows = np.stack([m.command(batch[i], POSE) for i in range(5)])
    np.testing.assert_array_equal(m.command(batch, last), rows)


def test_normalized_mapping_spans_its_box():
    m = NormalizedMapping(n_arms=2, max_tilt_rad=0.4, max_yaw_rad=1.0)
    low, high = m.bounds
    np.testing.assert_array_equal(m.command(-np.ones(14)), low)
    np.testing.assert_allclose(m.command(np.ones(14)), high)
    assert low[0] == WORKSPACE_LOW[0] and high[9] == WORKSPACE_HIGH[2]
    assert (low[3], high[5], high[12]) == (-0.4, 1.0, 1.0)
    assert m.space.dtype == np.float32 and m.space.shape == (14,)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"max_translation_m": 0.0}, "max_translation_m"),
        ({"max_rotation_rad": 2.0}, "max_rotation_rad"),
        ({"gripper": "toggle"}, "gripper"),
        ({"n_arms": 3}, "n_arms"),
    ],
)
def test_bad_mapping_settings_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RelativeMapping(**kwargs)


def test_bad_actions_raise():
    m = RelativeMapping()
    with pytest.raises(ValueError, match="NaN"):
        m.command(np.r_[np.nan, np.zeros(6)], POSE)
    with pytest.raises(ValueError, match="shape"):
        m.command(np.zeros(6), POSE)
    with pytest.raises(_core.ShapeError):
        _core.apply_pose_delta(np.zeros(6), np.zeros(6))
    with pytest.raises(_core.ShapeError, match="targets"):
        _core.pose_delta(np.zeros(7), np.zeros(14))
    with pytest.raises(_core.NonFiniteError):
        _core.pose_delta(np.zeros(7), np.r_[np.nan, np.zeros(6)])


@pytest.mark.parametrize("env_id", [PLUG_CLEAR, MICROWAVE])
@pytest.mark.parametrize("wrapper", [RelativeCommand, NormalizedCommand])
@pytest.mark.parametrize("flat", [False, True])
def test_check_env_is_clean_through_the_wrappers(env_id, wrapper, flat):
    env = select_observation(wrapper(gym.make(env_id)), flat=flat)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    assert [str(w.message) for w in caught] == []


def test_relative_random_actions_stay_reachable_and_observations_in_their_spaces():
    env = select_observation(RelativeCommand(gym.make(PLUG_CLEAR)), flat=True)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    converged = clipped = 0
    for _ in range(300):
        obs, _, term, trunc, info = env.step(rng.normal(0.0, 1.0, 7).astype(np.float32))
        assert env.observation_space.contains(obs)
        converged += info["ik_converged"]
        clipped += info["command_clipped"]
        if term or trunc:
            obs, _ = env.reset()
    # Under the env's own absolute Box a unit Gaussian leaves most steps unconverged (docs/rl.md).
    assert converged >= 0.95 * 300 and clipped == 0


def test_selector_flattens_in_the_given_order():
    env = gym.make(CONVEYOR_SORT, obs_history=3)
    sel = ObservationSelector(env.observation_space, ("task_state", "execution"), flat=True)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(
        sel(obs), np.concatenate([obs["task_state"], obs["execution"].ravel()])
    )
    batch = {k: np.stack([v, v]) for k, v in obs.items()}
    np.testing.assert_array_equal(sel(batch)[1], sel(obs))
    with pytest.raises(ValueError, match="not in"):
        ObservationSelector(env.observation_space, ("wrist",))


def test_sb3_vec_env_equals_the_vector_env_step_for_step():
    n, limit = 3, 25
    sb3 = make_vec_env(
        PLUG_CLEAR,
        n,
        seed=7,
        action="absolute",
        max_episode_steps=limit,
        monitor=False,
    )
    envs = [gym.make(PLUG_CLEAR, max_episode_steps=limit) for _ in range(n)]
    obs = sb3.reset()
    single = [env.reset(seed=7 + i) for i, env in enumerate(envs)]
    rng = np.random.default_rng(2)
    ended = 0
    for _ in range(2 * limit + 5):
        for i in range(n):
            np.testing.assert_array_equal(obs["state"][i], single[i][0]["state"])
            np.testing.assert_array_equal(obs["task_state"][i], single[i][0]["task_state"])
        actions = np.stack([info["command"] for _, info in single])
        actions[:, :3] += rng.normal(0.0, 0.003, (n, 3))
        obs, rewards, dones, infos = sb3.step(actions)
        for i, env in enumerate(envs):
            o, r, term, trunc, info = env.step(actions[i])
            assert rewards[i] == np.float32(r) and dones[i] == (term or trunc)
            if dones[i]:
                ended += 1
                np.testing.assert_array_equal(infos[i]["terminal_observation"]["state"], o["state"])
                assert infos[i]["TimeLimit.truncated"] == (trunc and not term)
                assert set(infos[i]["episode_stages"]) == {"grasped", "aligned", "inserted"}
                single[i] = env.reset()
            else:
                single[i] = (o, info)
    assert ended == 2 * n


def test_multi_input_and_mlp_policies_work_out_of_the_box():
    from stable_baselines3 import PPO

    for flat, policy in ((False, "MultiInputPolicy"), (True, "MlpPolicy")):
        venv = make_vec_env(TOSS, 2, seed=0, flatten_obs=flat, max_episode_steps=40)
        model = PPO(policy, venv, n_steps=64, batch_size=64, n_epochs=1, device="cpu")
        model.learn(256)
        assert model.num_timesteps >= 256


def test_gymnasium_normalize_observation_on_the_flattened_keys():
    env = gym.wrappers.NormalizeObservation(
        select_observation(RelativeCommand(gym.make(CONVEYOR_SORT)), flat=True)
    )
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, *_ = env.step(env.action_space.sample())
    assert obs.dtype == np.float32 or obs.dtype == np.float64
    assert np.isfinite(obs).all() and np.abs(obs).max() < 50


def test_vec_normalize_sees_every_float_key():
    venv = VecNormalize(make_vec_env(CONVEYOR_SORT, 2, seed=0))
    obs = venv.reset()
    assert set(obs) == {"state", "task_state"}
    for _ in range(5):
        obs, *_ = venv.step(np.zeros((2, 7), dtype=np.float32))
    assert all(np.isfinite(v).all() for v in obs.values())
    assert set(venv.obs_rms) == {"state", "task_state"}


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_a_short_run_trains_evaluates_checkpoints_and_resumes(algo, tmp_path):
    out = tmp_path / algo
    kwargs = dict(
        n_envs=2,
        eval_every=500,
        eval_episodes=2,
        checkpoint_every=500,
        max_episode_steps=60,
        progress=False,
    )
    first = train_rl(PLUG_CLEAR, algo, out, steps=1000, **kwargs)
    # PPO finishes its last rollout (n_steps x n_envs = 256 steps).
    assert 1000 <= first.timesteps <= 1024
    for name in ("model.zip", "vecnormalize.pkl", "curve.png", "logs/progress.csv"):
        assert (out / name).is_file(), name
    assert (out / "checkpoints" / "last.zip").is_file()
    assert any(p.name.startswith("events.out.tfevents") for p in (out / "logs").iterdir())
    rows = (out / "eval.csv").read_text().splitlines()
    assert rows[0].split(",")[:2] == ["timesteps", "success_rate"] and "grasped_rate" in rows[0]
    steps = [int(r.split(",")[0]) for r in rows[1:]]
    assert steps[:2] == [0, 500] and steps[-1] == first.timesteps
    with pytest.raises(RLError, match="exists"):
        train_rl(PLUG_CLEAR, algo, out, steps=1000, **kwargs)
    with pytest.raises(RLError, match="other settings"):
        train_rl(
            PLUG_CLEAR,
            algo,
            out,
            steps=1000,
            resume=True,
            seed=1,
            **{**kwargs, "n_envs": 4},
        )
    second = train_rl(PLUG_CLEAR, algo, out, steps=1500, resume=True, **kwargs)
    assert 1500 <= second.timesteps <= 1536
    assert int((out / "eval.csv").read_text().splitlines()[-1].split(",")[0]) == second.timesteps
    assert json.loads((out / "settings.json").read_text())["steps"] == 1500


@pytest.mark.parametrize("seed, n_envs", [(100, 1), (99, 10_001), (-1, 1)])
def test_training_seeds_that_could_reach_the_held_out_ones_raise(seed, n_envs, tmp_path):
    with pytest.raises(RLError, match="held-out"):
        train_rl(PLUG_CLEAR, "ppo", tmp_path / "x", seed=seed, n_envs=n_envs)


@pytest.mark.parametrize("gripper", ["absolute", "delta"])
def test_action_for_inverts_the_relative_mapping(gripper):
    m = RelativeMapping(gripper=gripper)
    a = np.random.default_rng(3).uniform(-1, 1, 7)
    np.testing.assert_allclose(m.action_for(m.command(a, POSE), POSE), a, atol=1e-6)


def test_operator_demonstrations_fill_a_sac_replay_buffer(tmp_path):
    from stable_baselines3 import SAC

    from ec2c_gym.rl.demos import add_demonstrations, operator_transitions

    venv = make_vec_env(PLUG_CLEAR, 2, flatten_obs=True)
    model = SAC("MlpPolicy", venv, buffer_size=5_000, device="cpu")
    transitions = list(operator_transitions(PLUG_CLEAR, 2, RelativeMapping()))
    # The operator still inserts the plug through the learner's one-tick action limits.
    assert sum(t[6] for t in transitions) == 2
    assert all(venv.observation_space.contains(t[0]) for t in transitions[::50])
    stats = add_demonstrations(model, iter(transitions))
    assert (stats.episodes, stats.successes) == (2, 2)
    assert stats.transitions == len(transitions) - len(transitions) % 2
    assert model.replay_buffer.size() == stats.transitions // 2
    np.testing.assert_array_equal(model.replay_buffer.actions[0, 0], transitions[0][2])
    np.testing.assert_array_equal(model.replay_buffer.observations[0, 1], transitions[1][0])


@pytest.mark.slow
def test_learning_curve_script_quick_run_and_report(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).parents[1] / "tools" / "rl_curves.py"
    run = [sys.executable, str(script), "--target", "wipe_press", "--seeds", "0", "1", "--quick"]
    out = ["--out", str(tmp_path / "runs")]
    proc = subprocess.run([*run, *out], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = tmp_path / "curves.md"
    doc.write_text("# curves\n<!-- table -->\nold\n<!-- /table -->\nafter\n")
    report = [sys.executable, str(script), "--report", *out, "--doc", str(doc)]
    proc = subprocess.run(report, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    text = doc.read_text()
    assert "old" not in text and text.endswith("<!-- /table -->\nafter\n")
    rows = [r for r in text.splitlines() if r.startswith("| wipe_press |")]
    assert len(rows) == 3 and "mean +- sd" in rows[-1]  # two seeds and their summary
    assert (tmp_path / "rl_curve_wipe_press.png").is_file()
