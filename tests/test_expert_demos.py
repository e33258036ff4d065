"""Demonstrations by the observation-only expert: ``ec2c-gym record --expert``."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

from ec2c_gym.chunking.planner import PAPER_HORIZON, PAPER_INTERP, observation_only_expert
from ec2c_gym.chunking.runner import ChunkRunner
from ec2c_gym.envs.registry import PLUG_BLIND

CLI = [sys.executable, "-m", "ec2c_gym.cli", "record"]
pytestmark = pytest.mark.lerobot


def test_an_expert_recording_holds_the_commands_the_chunked_expert_executes(tmp_path):
    """Each recorded frame's action is the command the observation-only expert sent at that
    tick when it runs its chunks through the paper's chunking in sync at zero latency; the
    metadata names the expert and no human model."""
    out = tmp_path / "data"
    args = ["--env", PLUG_BLIND, "--episodes", "2", "--expert", "--seed", "3", "--out", str(out)]
    done = subprocess.run([*CLI, *args], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    meta = [json.loads(line) for line in (out / "meta" / "ec2c_episodes.jsonl").open()]
    assert [m["operator"].split(":")[0] for m in meta] == ["expert", "expert"]
    assert all(m["human_model"] is None and m["success"] for m in meta)
    assert meta[0]["operator_settings"]["latency_s"] == 0.0
    assert meta[0]["operator_stats"]["inferences"] > 1
    frames = pd.concat(pd.read_parquet(f) for f in sorted((out / "data").rglob("*.parquet")))
    env = gym.make(PLUG_BLIND, obs_mode="EC", obs_history=1, task_state=True)
    planner = observation_only_expert(PLUG_BLIND, PAPER_HORIZON, PAPER_INTERP, "sync")
    runner = ChunkRunner(env, planner, mode="sync", horizon=PAPER_HORIZON, interp=PAPER_INTERP,
                         latency=0.0)  # fmt: skip
    planner.exec_horizon = runner.executor.exec_horizon
    sent: list[np.ndarray] = []
    runner.run_episode(meta[0]["seed"], on_step=lambda *s: sent.append(s[-1]["command"]))
    recorded = np.stack(frames[frames.episode_index == 0]["action"].to_numpy())
    np.testing.assert_allclose(recorded, np.array(sent), atol=1e-6)  # float32 in the dataset
    env.close()


def test_the_expert_refuses_the_vector_env(tmp_path):
    out = tmp_path / "x"
    args = ["--env", PLUG_BLIND, "--episodes", "2", "--expert", "--num-envs", "2"]
    done = subprocess.run([*CLI, *args, "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "fork of one env" in done.stderr and not out.exists()
