"""LeRobot's env registry on our envs: ``lerobot-eval`` and ``lerobot-train``'s periodic evaluation
run on them through the ``ec2c`` EnvConfig, found by LeRobot's plugin discovery."""

from __future__ import annotations

import json
import os
import shlex
import subprocess

import gymnasium as gym
import numpy as np
import pytest
from lerobot_cli import lerobot_train_command
from readme_blocks import doc_blocks

pytest.importorskip("lerobot")

from ec2c_gym.datasets.record import record
from ec2c_gym.envs.registry import MICROWAVE, PLUG_CLEAR, entry
from ec2c_gym.policies.lerobot_env import EC2CEnvConfig, LeRobotObservation

pytestmark = pytest.mark.lerobot

ENV = PLUG_CLEAR
_DISCOVER = "--env.discover_packages_path=ec2c_gym.policies"


def test_the_config_makes_the_env_lerobot_reads():
    cfg = EC2CEnvConfig(task=MICROWAVE, cameras=["head"], episode_length=5)
    assert cfg.type == "ec2c" and cfg.gym_id == f"ec2c/{MICROWAVE}"
    env = gym.make(cfg.gym_id, **cfg.gym_kwargs)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    # The keys LeRobot maps, with the shapes the config's features promise.
    for key, feature in cfg.features.items():
        if key == "action":
            assert env.action_space.shape == feature.shape
        elif key.startswith("pixels/"):
            assert obs["pixels"][key.split("/")[1]].shape == feature.shape
        else:
            assert obs[key].shape == feature.shape
        assert key in cfg.features_map
    inner = env.unwrapped
    np.testing.assert_array_equal(obs["agent_pos"], inner.last_step()[0]["state"])
    steps = 0
    truncated = False
    while not truncated:
        *_, truncated, _ = env.step(inner.last_step()[1]["command"])
        steps += 1
    assert steps == 5
    assert env.get_wrapper_attr("task_description").startswith("Press the button")
    # LeRobot reads both names on the outermost env of its vector env, and renders it.
    assert isinstance(env, LeRobotObservation)
    assert env.task == env.task_description == entry(MICROWAVE).task_text
    assert env.render().shape == (cfg.render_height, cfg.render_width, 3)


def test_an_unknown_task_is_a_value_error_naming_the_ids():
    with pytest.raises(ValueError, match=PLUG_CLEAR):
        EC2CEnvConfig(task="EC2C-Nope-v1")
    with pytest.raises(ValueError, match="episode_length"):
        EC2CEnvConfig(episode_length=0)


def _changed(arg: str, changes: dict[str, str]) -> str:
    key = arg.split("=")[0]
    return f"{key}={changes[key]}" if key in changes else arg


def _run(cmd: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1200)


@pytest.mark.slow
def test_lerobot_train_evaluates_on_the_env_and_lerobot_eval_runs_its_checkpoint(tmp_path):
    data = tmp_path / "plug"
    record(ENV, 3, data, progress=False)
    env_args = [_DISCOVER, "--env.type=ec2c", f"--env.task={ENV}", "--env.episode_length=40"]
    evaluation = ["--eval_freq=2", "--eval.n_episodes=1", "--eval.batch_size=1"]
    train = _run(lerobot_train_command("chunk_mlp", data, tmp_path / "out", *env_args, *evaluation))
    assert train.returncode == 0, train.stderr[-3000:]
    assert "Eval policy at step 2" in train.stdout + train.stderr
    checkpoint = tmp_path / "out" / "checkpoints" / "last" / "pretrained_model"
    # The docs' recipe as written, on this checkpoint, shorter.
    (recipe,) = doc_blocks("bash", "lerobot-eval --env.discover_packages_path")
    argv = shlex.split(recipe.replace("\\\n", " "))
    changes = {"--policy.path": str(checkpoint), "--eval.n_episodes": "2"}
    argv = [_changed(a, changes) for a in argv]
    out = ["--env.episode_length=40", f"--output_dir={tmp_path / 'eval'}"]
    evaluated = _run([*argv, *out])
    assert evaluated.returncode == 0, evaluated.stderr[-3000:]
    overall = json.loads((tmp_path / "eval" / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 2
    assert 0.0 <= overall["pc_success"] <= 100.0


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["act", "diffusion"])
def test_stock_lerobot_policies_train_and_evaluate_with_a_video_of_every_episode(tmp_path, policy):
    """LeRobot's own ACT and Diffusion Policy: ``lerobot-train`` a few steps on a recording,
    ``lerobot-eval`` on the env, no warning about the task, an mp4 of every episode."""
    import av

    data = tmp_path / "plug"
    record(ENV, 3, data, progress=False)
    stock = [f"--policy.type={policy}", "--policy.discover_packages_path=ec2c_gym.policies"]
    if policy == "diffusion":  # the U-Net's horizon and LeRobot's 16-row default chunk
        stock += ["--policy.n_obs_steps=2", "--policy.horizon=16", "--policy.n_action_steps=8"]
    train = _run(lerobot_train_command(policy, data, tmp_path / "out", *stock))
    assert train.returncode == 0, train.stderr[-3000:]
    checkpoint = tmp_path / "out" / "checkpoints" / "last" / "pretrained_model"
    evaluated = _run(
        [
            "lerobot-eval",
            _DISCOVER,
            "--env.type=ec2c",
            f"--env.task={ENV}",
            "--env.episode_length=30",
            f"--policy.path={checkpoint}",
            "--policy.device=cpu",
            "--eval.n_episodes=2",
            "--eval.batch_size=2",
            f"--output_dir={tmp_path / 'eval'}",
        ]
    )
    assert evaluated.returncode == 0, evaluated.stderr[-3000:]
    assert "does not have 'task_description' and 'task'" not in evaluated.stderr
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    videos = sorted((tmp_path / "eval" / "videos").rglob("*.mp4"))
    assert len(videos) == info["overall"]["n_episodes"] == 2
    listed = {p.rsplit("/", 1)[-1] for p in info["overall"]["video_paths"]}
    assert listed == {v.name for v in videos}
    for video in videos:
        with av.open(str(video)) as container:
            frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        assert len(frames) >= 30 and frames[0].shape == (240, 320, 3)
        assert frames[0].std() > 5  # a rendered scene, not a blank frame


@pytest.mark.slow
def test_the_stock_act_recipe_runs_as_written(tmp_path):
    """docs/policies.md's stock-ACT recipe, command by command, shortened: 3 demonstrations, 2
    training steps, 1 short episode; every other flag as the docs give it."""
    (recipe,) = doc_blocks("bash", "lerobot-train --policy.type=act")
    commands = [shlex.split(line) for line in recipe.replace("\\\n", " ").splitlines() if line]
    assert [c[0] for c in commands] == ["ec2c-gym", "lerobot-train", "lerobot-eval"]
    shorter = {
        "--episodes": "3",
        "--steps": "2",
        "--eval.n_episodes": "1",
    }
    record_cmd, train_cmd, eval_cmd = commands
    record_cmd = [
        shorter.get(prev, a) for prev, a in zip(["", *record_cmd[:-1]], record_cmd, strict=True)
    ]
    train_cmd = [_changed(a, shorter) for a in train_cmd] + ["--save_freq=2"]
    eval_cmd = [_changed(a, shorter) for a in eval_cmd] + ["--env.episode_length=30"]
    for cmd in (record_cmd, train_cmd, eval_cmd):
        proc = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            cwd=tmp_path,
            timeout=1200,
            env={**os.environ, "HF_HUB_OFFLINE": "1"},
        )
        assert proc.returncode == 0, (cmd[0], proc.stderr[-3000:])
    # The stock policy, with the recipe's sizes, under LeRobot's evaluator, at held-out seeds.
    config = json.loads(
        (tmp_path / "outputs/act_wipe/checkpoints/last/pretrained_model/config.json").read_text()
    )
    assert config["type"] == "act" and config["dim_model"] == 128 and config["chunk_size"] == 60
    info = json.loads((tmp_path / "outputs/act_wipe_eval/eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1
    assert len(list((tmp_path / "outputs/act_wipe_eval/videos").rglob("*.mp4"))) == 1
