"""Learned policies: training views, prefix conditioning, training, checkpoints, evaluation."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("torch", reason="needs the lerobot extra")
import torch
from lerobot_cli import lerobot_train_command

import ec2c_gym  # noqa: F401
from ec2c_gym import _core
from ec2c_gym.chunking.runner import ChunkRunner
from ec2c_gym.datasets.record import record
from ec2c_gym.datasets.training_view import IO_NAMES, TrainingView
from ec2c_gym.envs.registry import PLUG_CLEAR
from ec2c_gym.policies.backbones import build_config, model_horizon, policy_class
from ec2c_gym.policies.checkpoint import CheckpointPolicy, save_checkpoint
from ec2c_gym.policies.evaluate import EvalError, evaluate, wilson
from ec2c_gym.policies.prefix import padded_prefix
from ec2c_gym.policies.spec import PolicySpec
from ec2c_gym.policies.train import TrainError, train

pytestmark = pytest.mark.lerobot

ENV = PLUG_CLEAR


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("policies") / "plug"
    record(ENV, 3, out, progress=False)
    return out


def _stack(view, items, key):
    return torch.stack([view[i][key] for i in items])


@pytest.mark.slow
@pytest.mark.parametrize("io", IO_NAMES)
@pytest.mark.parametrize(
    "options",
    [{}, {"flatten_history": True}, {"window_environment_state": True}, {"relative_targets": True}],
)
def test_the_tensorised_path_equals_lerobot_items(data, io, options):
    view = TrainingView(data, io, 3, 5, step=3, environment_state=True, **options)
    n = len(view)
    items = [0, 1, 2, 40, n // 2, n - 2, n - 1]  # starts and ends of episodes pad
    batch = view.batch(items)
    keys = ["observation.state", "observation.state_is_pad", "action", "action_is_pad"]
    for key in [*keys, "observation.environment_state"]:
        assert torch.equal(batch[key], _stack(view, items, key)), key
    assert batch["action_is_pad"].any() and batch["observation.state_is_pad"].any()


def test_shared_pose_statistics_pool_e_and_c_where_both_are_read(data):
    """With ``shared_pose_stats`` EC2C's E and C get one scale: the moments of the E and C
    samples pooled, so the constant commanded roll is scaled by E's spread, not by the floor;
    an I/O that reads one column keeps its own."""
    import pandas as pd

    frames = pd.concat(pd.read_parquet(f) for f in sorted((data / "data").rglob("*.parquet")))
    e = np.stack(frames["observation.execution"].to_numpy())
    c = np.stack(frames["observation.command"].to_numpy())
    both = np.concatenate([e, c])
    view = TrainingView(data, "EC2C", 2, 5, step=3, flatten_history=True)  # the default
    state = view.stats["observation.state"]
    np.testing.assert_allclose(state["mean"][:7], both.mean(0), atol=1e-5)
    np.testing.assert_allclose(state["std"][:7], both.std(0), rtol=1e-3, atol=1e-6)
    np.testing.assert_array_equal(state["mean"][:7], state["mean"][7:14])  # E and C alike
    np.testing.assert_array_equal(state["min"][7:14], both.min(0).astype(np.float32))
    own = TrainingView(data, "EC2C", 1, 5, shared_pose_stats=False).stats["observation.state"]
    own_c = own["std"][3 + 7]
    assert own_c == pytest.approx(1e-3)  # C's roll alone: constant, so the floor
    assert state["std"][3 + 7] >= e[:, 3].std() / np.sqrt(2) > own_c  # pooled: E's spread
    for io, column in (("E2E", e), ("E2C", e), ("C2C", c)):  # one column read: its own
        one = TrainingView(data, io, 1, 5).stats["observation.state"]
        np.testing.assert_allclose(one["mean"], column.mean(0), atol=1e-5)


def test_view_statistics_are_floored_tiled_and_include_the_task_state(data):
    view = TrainingView(data, "EC2C", 4, 5, step=3, environment_state=True, flatten_history=True)
    state = view.stats["observation.state"]
    assert state["std"].shape == (4 * 14,) and state["std"].min() >= 1e-3
    np.testing.assert_array_equal(state["mean"][:14], state["mean"][14:28])  # tiled per row
    assert view.input_features["observation.state"].shape == (4 * 14,)
    assert "observation.environment_state" in view.stats
    # The commanded roll and pitch are constant: their std is the floor, not ~1e-7.
    assert view.stats["action"]["std"][3] == pytest.approx(1e-3)
    rel = TrainingView(data, "E2C", 1, 30, step=3, relative_targets=True)
    assert rel.stats["action"]["std"][0] < view.stats["action"]["std"][0]
    # Per row: the first row of a relative chunk spans less than the pooled rows do.
    rows = TrainingView(data, "E2C", 1, 30, step=3, relative_targets=True, row_stats=True)
    per_row, pooled = rows.stats["action"], rel.stats["action"]
    assert per_row["min"].shape == (30, 7)
    span = per_row["max"] - per_row["min"]
    assert (span[0, :3] < span[-1, :3]).all()
    np.testing.assert_allclose(per_row["max"].max(0), pooled["max"], rtol=1e-6)
    with pytest.raises(ValueError, match="row_stats needs relative_targets"):
        TrainingView(data, "E2C", 1, 30, step=3, row_stats=True)


def test_targets_lie_on_the_executors_grid(data):
    """Row j of a chunk planned at t is the command at t + (j+1)s - 1; row j of the committed
    prefix the executor hands out is the command of the old buffer at that same tick."""
    view = TrainingView(data, "E2C", 1, 4, step=3)
    assert view.target_offsets == [2, 5, 8, 11]
    ex = _core.ChunkExecutor(1, horizon=4, exec_horizon=2, interp=3, mode="inpaint")
    ex.reset(np.array([0.0]))
    ex.begin_inference(0)
    ex.deliver_chunk(np.array([[1.0], [2.0], [3.0], [4.0]]))
    sent = [ex.tick()[0] for _ in range(6)]  # E * k ticks, then the next inference
    committed = ex.begin_inference(4)  # 4 ticks: ceil(4 / 3) = 2 committed model steps
    prefix, mask = committed.prefix, committed.mask
    assert mask.tolist() == [1.0, 1.0, 0.0, 0.0]
    # The old chunk's row j + 2 is reached at the end of the new chunk's model step j.
    assert prefix[:, 0].tolist() == [3.0, 4.0, 4.0, 4.0] and sent[2] == 1.0 and sent[5] == 2.0
    # The training rule builds the same padded prefix from the same committed rows.
    rows = torch.tensor(prefix[None], dtype=torch.float32)
    again, again_mask = padded_prefix(rows, rows[:, 0], torch.tensor([2]))
    assert torch.equal(again, rows) and again_mask.tolist() == [mask.tolist()]


@pytest.mark.parametrize("io", IO_NAMES)
def test_train_and_evaluate_every_io(data, tmp_path, io):
    result = train(data, io, tmp_path / io, steps=12, eval_every=6, progress=False)
    assert result.steps == 12 and np.isfinite(result.best_val_loss)
    lines = (tmp_path / io / "loss.csv").read_text().splitlines()
    assert lines[0] == "step,train_loss,val_loss" and len(lines) == 3
    assert (tmp_path / io / "loss.png").stat().st_size > 0
    summary = evaluate(tmp_path / io, episodes=1, progress=False, out=tmp_path / "ev")
    assert summary.success.n == 1 and set(summary.stages) == {"grasped", "aligned", "inserted"}
    saved = json.loads((tmp_path / "ev" / "eval.json").read_text())
    assert saved["seeds"] == [1_000_000]
    assert "| success |" in (tmp_path / "ev" / "eval.md").read_text()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("backbone", "inpaint", "t_obs"), [("act", False, 2), ("diffusion", True, 2), ("flow", True, 2)]
)
def test_train_and_evaluate_act_diffusion_and_flow(data, tmp_path, backbone, inpaint, t_obs):
    out = tmp_path / backbone
    train(
        data,
        "EC2C",
        out,
        policy=backbone,
        inpaint=inpaint,
        obs_history=t_obs,
        steps=4,
        eval_every=2,
        progress=False,
    )
    spec = PolicySpec.load(out / "pretrained_model")
    assert (spec.backbone, spec.obs_history, spec.model_horizon) == (
        backbone,
        t_obs,
        model_horizon(backbone),
    )
    for mode in ("sync", "inpaint"):
        summary = evaluate(out, episodes=1, mode=mode, progress=False)
        assert summary.reports[0]["n_inferences"] > 0


def _policy(data, backbone, io="EC2C", t_obs=2, k_max=0):
    from lerobot.policies.factory import make_pre_post_processors

    flatten = backbone != "diffusion"
    view = TrainingView(
        data,
        io,
        t_obs,
        model_horizon(backbone),
        step=3,
        environment_state=True,
        flatten_history=flatten,
    )
    config = build_config(backbone, view, t_obs, k_max)
    torch.manual_seed(0)
    policy = policy_class(config)(config)
    stats = dict(view.stats)
    if k_max:
        stats["observation.command_prefix"] = stats["action"]
    pre, post = make_pre_post_processors(config, dataset_stats=stats)
    spec = PolicySpec(
        backbone,
        io,
        t_obs,
        3,
        30,
        model_horizon(backbone),
        flatten,
        k_max,
        False,
        ENV,
        str(data),
        (0, 1, 2),
    )
    return policy, pre, post, spec


def _obs(spec):
    env = gym.make(ENV, **spec.env_kwargs())
    obs, info = env.reset(seed=7)
    return obs, info


@pytest.mark.parametrize("backbone", ["mlp", "act", "diffusion", "flow"])
def test_a_checkpoint_round_trip_gives_bit_identical_chunks(data, tmp_path, backbone):
    loaded = _policy(data, backbone, k_max=0)
    save_checkpoint(tmp_path / "ckpt", *loaded)
    obs, _ = _obs(loaded[3])
    before = CheckpointPolicy(loaded, seed=3)
    after = CheckpointPolicy(tmp_path / "ckpt", seed=3)
    before.reset()
    after.reset()
    a, b = before(obs), after(obs)
    assert a.shape == (30, 7) and np.array_equal(a, b)


@pytest.mark.parametrize("backbone", ["mlp", "diffusion", "flow"])
def test_the_prefix_conditions_the_chunk(data, backbone):
    policy = CheckpointPolicy(_policy(data, backbone, k_max=10))
    obs, info = _obs(policy.spec)
    command = np.asarray(info["command"])
    prefix, mask = np.tile(command, (30, 1)), np.zeros(30)
    policy.reset()
    plain = policy(obs, prefix, mask)
    moved, committed = prefix.copy(), mask.copy()
    moved[:5, 0] += 0.05
    committed[:5] = 1.0
    policy.reset()  # the same sampling noise
    assert not np.allclose(policy(obs, moved, committed), plain)
    with pytest.raises(ValueError, match="prefix"):
        policy(obs)


@pytest.mark.slow
def test_an_inpainting_policy_reproduces_its_prefix_better(data, tmp_path):
    """Trained with the committed prefix as an input, the model's first rows follow the prefix
    on held-out windows more closely than the same model trained without it."""
    errors = {}
    for k_max in (0, 10):
        run = tmp_path / f"k{k_max}"
        train(
            data, "EC2C", run, steps=400, eval_every=400, inpaint=k_max > 0, seed=0, progress=False
        )
        policy = CheckpointPolicy(run / "pretrained_model")
        view = TrainingView(
            data,
            "EC2C",
            1,
            30,
            step=3,
            environment_state=True,
            flatten_history=True,
            relative_targets=True,
        )
        val = np.flatnonzero(view.episode_of_item == _val_episode(run))[::25]
        batch = view.batch(val, previous_target=True)
        prefix, mask = padded_prefix(
            batch["action"], batch["action_previous"], torch.full((len(val),), 5)
        )
        err = []
        for i in range(len(val)):
            obs = {
                "state": batch["observation.state"][i].numpy(),
                "task_state": batch["observation.environment_state"][i].numpy(),
                "execution": batch["observation.state"][i, :7].numpy(),
            }
            anchor = obs["execution"].astype(np.float64)
            absolute = prefix[i].double().numpy() + anchor
            chunk = policy(obs, absolute, mask[i].numpy()) if k_max else policy(obs)
            err.append(np.abs(chunk[:5, :3] - absolute[:5, :3]).mean())
        errors[k_max] = float(np.mean(err))
    assert errors[10] < errors[0], errors


def _val_episode(run: Path) -> int:
    (episode,) = json.loads((run / "split.json").read_text())["validation_episodes"]
    return episode


@pytest.mark.slow
def test_an_interrupted_training_resumes_to_the_same_model(data, tmp_path, monkeypatch):
    from ec2c_gym.policies import train as train_module

    train(data, "E2C", tmp_path / "whole", steps=30, eval_every=10, progress=False)
    real = train_module._Run.train_step

    def interrupted(self, batch_size):
        if self.step == 20:
            raise KeyboardInterrupt
        return real(self, batch_size)

    monkeypatch.setattr(train_module._Run, "train_step", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train(data, "E2C", tmp_path / "cut", steps=30, eval_every=10, progress=False)
    monkeypatch.setattr(train_module._Run, "train_step", real)
    result = train(
        data, "E2C", tmp_path / "cut", steps=30, eval_every=10, resume=True, progress=False
    )
    assert result.steps == 30
    a = torch.load(tmp_path / "whole/checkpoints/last/training_state.pt", weights_only=False)
    b = torch.load(tmp_path / "cut/checkpoints/last/training_state.pt", weights_only=False)
    for key, value in a["model"].items():
        assert torch.equal(value, b["model"][key]), key
    assert a["history"] == b["history"]


@pytest.mark.slow
def test_bad_training_and_evaluation_arguments(data, tmp_path):
    with pytest.raises(TrainError, match="not a recorded dataset"):
        train(tmp_path / "nothing", "EC2C", tmp_path / "o")
    with pytest.raises(TrainError, match="but ACT"):
        train(data, "EC2C", tmp_path / "o", policy="act", inpaint=True)
    with pytest.raises(TrainError, match="io must be"):
        train(data, "E2X", tmp_path / "o")
    for val in ([], [99], [0, 1, 2]):
        with pytest.raises(TrainError, match="val_episodes must name episodes"):
            train(data, "E2C", tmp_path / "o", steps=2, val_episodes=val, progress=False)
    train(data, "E2C", tmp_path / "chosen", steps=2, eval_every=2, val_episodes=[1],
          progress=False)  # fmt: skip
    split = json.loads((tmp_path / "chosen" / "split.json").read_text())
    assert split == {"validation_episodes": [1]}
    train(data, "E2C", tmp_path / "run", steps=2, eval_every=2, progress=False)
    with pytest.raises(TrainError, match="exists"):
        train(data, "E2C", tmp_path / "run", steps=2)
    with pytest.raises(TrainError, match="other settings"):
        train(data, "E2C", tmp_path / "run", steps=3, resume=True)
    with pytest.raises(EvalError, match="overlap the 3 training seeds"):
        evaluate(tmp_path / "run", episodes=2, seed_start=1)
    with pytest.raises(EvalError, match="mode"):
        evaluate(tmp_path / "run", mode="fast")
    with pytest.raises(EvalError, match="output folder"):
        evaluate(tmp_path / "run", episodes=1, video=1)
    summary = evaluate(tmp_path / "run", episodes=2, video=1, out=tmp_path / "v", progress=False)
    gifs = sorted((tmp_path / "v").glob("video_*.gif"))
    assert [g.name for g in gifs] == [f"video_{summary.seeds[0]}.gif"]  # the first episode only
    import imageio.v3 as iio

    assert iio.imread(gifs[0], index=None).shape[1:3] == (240, 320)
    with pytest.raises(EvalError, match="start_stage: stage must be one of"):
        evaluate(tmp_path / "run", episodes=1, start_stage="opened")
    with pytest.raises(EvalError, match="not an ec2c-gym policy"):
        evaluate(tmp_path)
    cli = [sys.executable, "-m", "ec2c_gym.cli"]
    rows = ["train", "--dataset", str(data), "--io", "EC2C", "--policy", "diffusion"]
    rows += ["--row-stats", "--no-shared-pose-stats", "--steps", "2", "--eval-every", "1"]
    proc = subprocess.run(
        [*cli, *rows, "--out", str(tmp_path / "r")], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    settings = json.loads((tmp_path / "r" / "train_settings.json").read_text())
    assert settings["row_stats"] and settings["shared_pose_stats"] is False
    for args in (
        ["train", "--dataset", str(tmp_path / "nothing"), "--io", "EC2C", "--out", "x"],
        ["train", "--dataset", str(data), "--io", "EC2C", "--steps", "0", "--out", "x"],
        ["eval", "--policy", str(tmp_path / "run"), "--seed-start", "0"],
        ["eval", "--policy", str(tmp_path / "run"), "--latency", "nan"],
    ):
        proc = subprocess.run(cli + args, capture_output=True, text=True)
        assert proc.returncode == 2, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


class _PrefixRecorder:
    """A chunk policy trained with the prefix input: records what the runner hands it."""

    uses_prefix = True

    def __init__(self):
        self.calls = []

    def reset(self, env, obs, info):
        self.hold = np.tile(np.asarray(info["command"]), (30, 1))

    def __call__(self, obs, prefix=None, mask=None):
        self.calls.append((prefix, mask))
        return self.hold


@pytest.mark.parametrize("mode", ["sync", "naive_async"])
def test_outside_inpaint_mode_a_prefix_policy_sees_nothing_committed(mode):
    env = gym.make(ENV, max_episode_steps=120)
    policy = _PrefixRecorder()
    ChunkRunner(env, policy, mode=mode, latency=0.1).run_episode(0)
    assert len(policy.calls) > 1
    for prefix, mask in policy.calls:
        assert prefix.shape == (30, 7) and not mask.any()
        np.testing.assert_array_equal(prefix, np.tile(prefix[0], (30, 1)))


def test_wilson_intervals():
    low, high = wilson(0, 20)
    assert low == 0.0 and high == pytest.approx(0.161, abs=1e-3)
    low, high = wilson(10, 20)
    assert (low, high) == pytest.approx((0.299, 0.701), abs=1e-3)


@pytest.mark.slow
def test_the_learned_baselines_script_runs_quick(tmp_path):
    script = Path(__file__).parents[1] / "tools" / "learned_baselines.py"
    proc = subprocess.run(
        [sys.executable, str(script), "--out", str(tmp_path), "--quick"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [r for r in (tmp_path / "baselines.md").read_text().splitlines() if "| EC2C-" in r]
    assert len(rows) == 6  # two cells per task, sync and an async mode for ConveyorSort
    assert len(json.loads((tmp_path / "baselines.json").read_text())) == 6


@pytest.mark.slow
@pytest.mark.parametrize(
    ("policy", "extra"),
    [
        ("chunk_mlp", []),
        ("flow_chunk", []),
        ("inpaint_diffusion", ["--policy.inpaint_k_max=0", "--policy.n_obs_steps=2"]),
    ],
)
def test_lerobot_train_trains_the_plugins(data, tmp_path, policy, extra):
    """LeRobot's own trainer finds the plugins (on the recorded keys, at 60 Hz), with their
    optimizer presets (the fused AdamW decoded by name), and resumes their checkpoints."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    cmd = lerobot_train_command(policy, data, tmp_path / "out", *extra, "--eval_freq=0")
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    saved = tmp_path / "out" / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((saved / "config.json").read_text())["type"] == policy
    optimizer = json.loads((saved / "train_config.json").read_text())["optimizer"]["type"]
    assert optimizer == ("adam" if policy == "inpaint_diffusion" else "adamw_fused")
    resume = ["lerobot-train", f"--config_path={saved / 'train_config.json'}", "--resume=true",
              "--steps=4", "--policy.discover_packages_path=ec2c_gym.policies"]  # fmt: skip
    proc = subprocess.run(resume, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "out" / "checkpoints" / "000004").is_dir()


def test_a_clipping_sampler_needs_actions_scaled_to_its_range():
    from lerobot.configs.types import NormalizationMode

    from ec2c_gym.policies import InpaintDiffusionConfig

    mean_std = {"ACTION": NormalizationMode.MEAN_STD, "STATE": NormalizationMode.MEAN_STD}
    with pytest.raises(ValueError, match="MIN_MAX"):
        InpaintDiffusionConfig(normalization_mapping=mean_std, device="cpu")
    InpaintDiffusionConfig(normalization_mapping=mean_std, clip_sample=False, device="cpu")
    assert InpaintDiffusionConfig(device="cpu").normalization_mapping["ACTION"] is (
        NormalizationMode.MIN_MAX
    )


def test_the_validation_period_defaults_per_backbone(data, tmp_path):
    from ec2c_gym.policies.train import DEFAULT_EVAL_EVERY, DEFAULT_STEPS

    assert DEFAULT_STEPS["flow"] > DEFAULT_STEPS["mlp"] and DEFAULT_EVAL_EVERY["flow"] == 1000
    for backbone, period in (("flow", 1000), ("mlp", 250)):
        out = tmp_path / backbone
        train(data, "EC2C", out, policy=backbone, steps=2, progress=False)
        settings = json.loads((out / "train_settings.json").read_text())
        assert settings["eval_every"] == period


@pytest.mark.parametrize("backbone", ["mlp", "flow"])
def test_batched_evaluation_runs_the_vector_env_with_the_checkpoints_chunks(
    data, tmp_path, backbone
):
    """``num_envs``: the same seeds and episodes as one env at a time; the batched chunks are
    the single ones to float32 rounding, each row's noise its own episode's."""
    run = tmp_path / backbone
    train(data, "EC2C", run, policy=backbone, steps=4, eval_every=2, progress=False)
    policy = CheckpointPolicy(run / "pretrained_model")
    env = gym.make(ENV, **policy.spec.env_kwargs())
    observations = [env.reset(seed=1_000_000 + s)[0] for s in range(3)]
    singles = []
    for obs in observations:
        policy.reset()
        singles.append(policy(obs))
    for row in range(3):
        policy.reset_row(row)
    batched = policy.chunk_batch(observations, rows=[0, 1, 2])
    np.testing.assert_allclose(batched, np.stack(singles), atol=1e-5)
    serial = evaluate(run, episodes=4, progress=False)
    vector = evaluate(run, episodes=4, progress=False, num_envs=3, out=tmp_path / "ev")
    assert vector.seeds == serial.seeds and vector.success.n == 4
    assert [r["seed"] for r in json.loads((tmp_path / "ev" / "eval.json").read_text())[
        "reports"]] == serial.seeds  # fmt: skip


def test_batched_evaluation_refuses_what_the_vector_env_cannot_run(data, tmp_path):
    run = tmp_path / "run"
    train(data, "EC2C", run, steps=2, eval_every=2, progress=False)
    for kwargs, match in (
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2, "start_stage": "inserted"}, "start_stage"),
        ({"num_envs": 2, "video": 1, "out": tmp_path / "v"}, "video"),
    ):
        with pytest.raises(EvalError, match=match):
            evaluate(run, episodes=2, progress=False, **kwargs)
    memory = tmp_path / "memory"
    train(data, "EC2C", memory, steps=2, eval_every=2, progress=False, memory=2)
    with pytest.raises(EvalError, match="memory"):
        evaluate(memory, episodes=2, progress=False, num_envs=2, out=tmp_path / "m")
    assert not (tmp_path / "m").exists() and not (tmp_path / "v").exists()
