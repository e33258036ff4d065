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
from ec2c_gym.policies.lerobot_env import EC2CEnvConfig

pytestmark = pytest.mark.lerobot

ENV = "EC2C-PlugClear-v8"
_DISCOVER = "--env.discover_packages_path=ec2c_gym.policies"


def test_the_config_makes_the_env_lerobot_reads():
    cfg = EC2CEnvConfig(task="EC2C-Microwave-v7", cameras=["head"], episode_length=5)
    assert cfg.type == "ec2c" and cfg.gym_id == "ec2c/EC2C-Microwave-v7"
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


def test_an_unknown_task_is_a_value_error_naming_the_ids():
    with pytest.raises(ValueError, match="EC2C-PlugClear-v8"):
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
