"""``ec2c-gym dagger``: the observation-only expert labels the learner's own rollouts, mixed by
chunk, into the recorder's aggregate; the result is a run ``ec2c-gym eval`` takes; a killed
run resumes losing at most the episode in progress; bad input exits 2, one line, nothing
written."""

from __future__ import annotations

import json
import shlex
import shutil
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

pytest.importorskip("torch", reason="needs the lerobot extra")
import torch
from readme_blocks import doc_blocks

from ec2c_gym.chunking.planner import (
    CommandRecorder,
    ObservedStart,
    OperatorChunkPolicy,
    TrueStart,
    observation_only_expert,
)
from ec2c_gym.chunking.report import EVAL_SEED_START
from ec2c_gym.cli import build_parser, main
from ec2c_gym.datasets.parts import load_episode_metadata
from ec2c_gym.datasets.record import record
from ec2c_gym.envs.registry import PLUG_CLEAR
from ec2c_gym.operators.observed import ObservationOnly
from ec2c_gym.policies import dagger as dagger_module
from ec2c_gym.policies import dagger_episode
from ec2c_gym.policies.dagger_episode import (
    dagger_setup,
    expert_view,
    learner_view,
)
from ec2c_gym.policies.spec import SPEC_FILE, PolicySpec
from ec2c_gym.policies.train import train

pytestmark = pytest.mark.lerobot


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A tiny run: 3 demonstrations, an MLP trained for 20 steps."""
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("dagger")
    record(PLUG_CLEAR, 3, root / "demos", progress=False)
    train(root / "demos", "EC2C", root / "run", steps=20, eval_every=10, progress=False)
    return root / "run"


def _dagger(run: Path, out: Path, *flags: str) -> int:
    return main(["dagger", "--policy", str(run), "--out", str(out), "--steps", "10", *flags])


def _dagger_meta(out: Path) -> list[dict]:
    return [m for m in load_episode_metadata(out / "data") if "dagger" in m]


class HoldE:
    """A stand-in learner: holds the latest execution (an E2C policy's view)."""

    uses_prefix = False

    def __init__(self, spec: PolicySpec) -> None:
        self.spec = spec

    def reset(self, env, obs, info) -> None:
        pass

    def __call__(self, obs, prefix=None, mask=None):
        return np.tile(np.asarray(obs["execution"])[-1], (self.spec.t_pred, 1))


def _spec(io: str, t_obs: int) -> PolicySpec:
    return PolicySpec("mlp", io, t_obs, 3, 30, 30, True, 0, True, PLUG_CLEAR, "demos", ())


def _setting(mode: str, beta: float) -> dict:
    return {"env_id": PLUG_CLEAR, "mode": mode, "latency": 0.1, "beta": beta, "round": 1}


# ---------------------------------------------------------------------------- the episode
@pytest.mark.parametrize("io", ["E2C", "C2C"])
def test_the_learner_sees_what_an_env_of_its_own_mode_observes(io):
    spec = _spec(io, 3)
    ec = gym.make(PLUG_CLEAR, **{**spec.env_kwargs(), "obs_mode": "EC"})
    own = gym.make(PLUG_CLEAR, **spec.env_kwargs())
    (a, _), (b, info) = ec.reset(seed=4), own.reset(seed=4)
    for _ in range(8):
        view = learner_view(a, spec.obs_mode)
        assert view.keys() == b.keys()
        for key in b:
            np.testing.assert_array_equal(view[key], b[key])
        a, *_ = ec.step(info["command"])
        b, *_, info = own.step(info["command"])


def _episode(mode: str, beta: float, t_obs: int = 2):
    """A stand-in learner's episode of seed 7: its frames and meta, the commands sent, the
    inference log and the executor."""
    setup = dagger_setup(HoldE(_spec("E2C", t_obs)), {**_setting(mode, beta), "policy": "hold"})
    sent = CommandRecorder(setup.env)
    setup.runner.env = sent
    episode = dagger_episode.dagger_episode(setup, 7)
    return episode, np.array(sent.commands), setup.policy.log, setup.runner.executor


@pytest.mark.parametrize("mode", ["sync", "naive_async", "inpaint"])
@pytest.mark.parametrize("beta", [1.0, 0.0])
def test_each_inference_labels_its_ticks_with_the_experts_chunk_on_its_own_time_line(mode, beta):
    """As a demonstration's frames hold the operator's commands, so that the window of an
    inference tick has the expert's chunk as its targets: row j at the tick + (j+1) k - 1."""
    episode, _, log, ex = _episode(mode, beta)
    labels = episode["frames"]["action"]
    checked = 0
    for inf, end in zip(log, [i.tick for i in log[1:]] + [len(labels)], strict=True):
        for j in range(ex.horizon):
            t = inf.tick + (j + 1) * ex.interp - 1
            if t < end:
                np.testing.assert_allclose(labels[t], inf.expert[j], atol=1e-12)
                checked += 1
    assert checked >= len(labels) // ex.interp - len(log)
    d = episode["meta"]["dagger"]
    assert d["expert_chunks"] == (d["chunks"] if beta else 0) and d["chunks"] > 0


@pytest.mark.parametrize("beta", [1.0, 0.0])
def test_windows_start_only_where_the_state_follows_the_labels_plan(beta):
    """Where the expert's chunk ran every frame may start a training window; where the
    learner's ran, its inference tick alone (the state then follows the learner's chunk)."""
    episode, _, log, _ = _episode("sync", beta)
    frames = episode["meta"]["dagger"]["train_frames"]
    ticks = len(episode["frames"]["action"])
    if beta:
        assert frames == list(range(log[0].tick, ticks))
    else:
        assert frames == [inf.tick for inf in log if inf.tick < ticks]


def test_the_training_items_are_the_frames_the_sidecar_allows(tmp_path):
    """``trainable_items``: a demonstration's every frame, a rollout's named frames only."""
    from ec2c_gym.policies.train import trainable_items

    class View:
        episode_of_item = np.repeat([0, 1], [5, 4])

    meta = [{"episode_index": 0}, {"episode_index": 1, "dagger": {"train_frames": [0, 2]}}]
    assert trainable_items(View(), meta).tolist() == [True] * 5 + [True, False, True, False]


def test_with_beta_1_in_inpainting_every_label_is_the_command_sent():
    episode, sent, _, _ = _episode("inpaint", 1.0)
    np.testing.assert_allclose(episode["frames"]["action"], sent, rtol=0, atol=1e-12)


def test_the_labels_leave_out_the_holds_of_sync():
    """In sync the robot holds while each inference runs; the expert's labels move on."""
    episode, sent, log, _ = _episode("sync", 1.0)
    labels = episode["frames"]["action"]
    for inf in log[1:-1]:
        held = sent[inf.tick : inf.tick + 6, :3]  # 0.1 s at 60 Hz
        assert np.abs(held - held[0]).max() == 0.0
    moving = [np.abs(np.diff(labels[i.tick : i.tick + 6, :3], axis=0)).max() for i in log[1:-1]]
    assert max(moving) > 1e-4


def test_where_the_learner_ran_the_labels_are_the_experts_not_the_commands_sent():
    episode, sent, _, _ = _episode("sync", 0.0, t_obs=1)
    labels = episode["frames"]["action"]
    moved = np.linalg.norm(labels[:, :3] - sent[:, :3], axis=1) > 1e-3
    assert moved.mean() > 0.5  # the expert moves on where the holding learner does not
    assert episode["meta"]["dagger"]["agreement_mm"] > 1.0


def test_the_expert_reads_the_observation_only_never_the_true_state():
    """The expert is the ceilings' observed planner; moving the true plug, which the
    observation does not show, leaves its chunk as it was (the privileged planner's moves)."""
    env = gym.make(PLUG_CLEAR, obs_mode="EC", obs_history=1)
    expert = observation_only_expert(PLUG_CLEAR, 30, 3, "sync")
    assert isinstance(expert, OperatorChunkPolicy) and isinstance(expert.start, ObservedStart)
    assert isinstance(expert._factory(), ObservationOnly)

    def chunks(move_mm: float) -> tuple[np.ndarray, np.ndarray]:
        obs, info = env.reset(seed=3)
        u = env.unwrapped
        u.data.qpos[u.task.plug_qpos.start] += move_mm / 1000
        mujoco.mj_forward(u.model, u.data)
        out = []
        for start in (ObservedStart(), TrueStart()):
            planner = observation_only_expert(PLUG_CLEAR, 30, 3, "sync")
            planner.start = start
            planner.reset(env, expert_view(obs), info)
            out.append(planner(expert_view(obs)))
        return out[0], out[1]

    observed, privileged = chunks(0.0)
    observed_moved, privileged_moved = chunks(20.0)
    np.testing.assert_array_equal(observed, observed_moved)
    assert np.abs(privileged - privileged_moved).max() > 1e-3


# ---------------------------------------------------------------------------- the command
def test_the_commands_defaults_are_the_modules():
    args = build_parser().parse_args(["dagger", "--policy", "r", "--out", "o"])
    assert (args.rounds, args.episodes, args.beta) == (
        dagger_module.DEFAULT_ROUNDS,
        dagger_module.DEFAULT_EPISODES,
        dagger_module.DEFAULT_BETA,
    )
    assert args.latency == dagger_module.LATENCY_S


def _edited(run: Path, tmp: Path, **changes) -> Path:
    """A copy of ``run`` with its spec changed."""
    copy = tmp / "edited"
    shutil.copytree(run, copy)
    path = copy / "pretrained_model" / SPEC_FILE
    path.write_text(json.dumps({**json.loads(path.read_text()), **changes}))
    return copy


def _without_spec(run: Path, tmp: Path) -> Path:
    copy = _edited(run, tmp)
    (copy / "pretrained_model" / SPEC_FILE).unlink()
    return copy


BAD = {
    "no run": (lambda run, tmp: tmp, (), "not a training run"),
    "no spec": (lambda run, tmp: _without_spec(run, tmp), (), "no ec2c_policy.json"),
    "no expert": (
        lambda run, tmp: _edited(run, tmp, env_id="EC2C-PlugClear-v6"),
        (),
        "no observation-only expert",
    ),
    "E2E": (lambda run, tmp: _edited(run, tmp, io="E2E"), (), "E2E policy"),
    "evaluation seeds": (
        lambda run, tmp: run,
        ("--seed-start", str(EVAL_SEED_START - 1), "--rounds", "1", "--episodes", "2"),
        "reach the evaluation seeds",
    ),
    "demonstration seeds": (lambda run, tmp: run, ("--seed-start", "0"), "demonstrations' seed"),
    "beta above 1": (lambda run, tmp: run, ("--beta", "1.5"), "--beta"),
    "beta below 0": (lambda run, tmp: run, ("--beta=-0.1",), "--beta"),
    "beta nan": (lambda run, tmp: run, ("--beta", "nan"), "--beta"),
    "no rounds": (lambda run, tmp: run, ("--rounds", "0"), "--rounds"),
    "temporal ensembling": (lambda run, tmp: run, ("--mode", "temporal_ensemble"), "--mode"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_input_exits_2_in_one_line_and_writes_nothing(run, tmp_path, capsys, case):
    make, flags, words = BAD[case]
    policy, out = make(run, tmp_path), tmp_path / "out"
    with pytest.raises(SystemExit) as exit_:
        _dagger(policy, out, *flags)
    assert exit_.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert words in line, line
    assert not out.exists()


def test_an_existing_out_is_refused_without_resume_and_left_as_it_was(run, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(SystemExit) as exit_:
        _dagger(run, out)
    assert exit_.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "exists" in line and "--resume" in line
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_the_python_error_is_a_value_error():
    assert issubclass(dagger_module.DaggerError, ValueError)
    with pytest.raises(dagger_module.DaggerError, match="beta must be"):
        dagger_module.plan("nowhere", beta=2)
    with pytest.raises(dagger_module.DaggerError, match="rounds"):
        dagger_module.plan("nowhere", rounds=0)


@pytest.mark.slow
def test_beta_1_in_inpainting_records_the_commands_sent_as_the_labels(run, tmp_path):
    out = tmp_path / "out"
    flags = ("--rounds", "1", "--episodes", "1", "--beta", "1", "--mode", "inpaint")
    assert _dagger(run, out, *flags) == 0
    (meta,) = _dagger_meta(out)
    frames = _frames(out)
    ep = frames[frames["episode_index"] == meta["episode_index"]]
    action = np.stack(ep["action"].to_numpy())
    command = np.stack(ep["observation.command"].to_numpy())
    np.testing.assert_allclose(action[:-1], command[1:], rtol=0, atol=1e-6)  # C[t+1], as recorded


@pytest.mark.slow
def test_a_killed_run_resumes_losing_at_most_the_episode_in_progress(run, tmp_path, monkeypatch):
    """Two rounds of two episodes, killed at the fourth episode: everything before it is
    kept; the resumed run ends with every round, its seeds below the evaluation seeds and
    disjoint, every episode naming its round, beta, policy and expert; ``eval`` takes it."""
    out, calls = tmp_path / "out", []
    real = dagger_episode.dagger_episode

    def killed(setup, seed):
        calls.append(seed)
        if len(calls) == 4:
            raise RuntimeError("killed")
        return real(setup, seed)

    monkeypatch.setattr(dagger_episode, "dagger_episode", killed)
    with pytest.raises(RuntimeError, match="killed"):
        _dagger(run, out, "--rounds", "2", "--episodes", "2")
    state = json.loads((out / "data/.ec2c_record/state.json").read_text())
    demos = len(load_episode_metadata(run.parent / "demos"))
    assert sum(p["episodes"] for p in state["parts"]) == demos + 3  # the fourth was lost
    monkeypatch.setattr(dagger_episode, "dagger_episode", real)
    assert _dagger(run, out, "--rounds", "2", "--episodes", "2", "--resume") == 0

    meta = _dagger_meta(out)
    seeds = [m["seed"] for m in meta]
    demo_seeds = {m["seed"] for m in load_episode_metadata(run.parent / "demos")}
    assert len(meta) == 4 and len(set(seeds)) == 4 and max(seeds) < EVAL_SEED_START
    assert not set(seeds) & demo_seeds
    assert [m["dagger"]["round"] for m in meta] == [1, 1, 2, 2]
    for m in meta:
        d = m["dagger"]
        assert d["beta"] == 0.5 ** d["round"] and "ObservationOnly" in d["expert"]
        assert d["policy"].endswith("pretrained_model")
    assert meta[0]["dagger"]["policy"] != meta[2]["dagger"]["policy"]  # round 1's policy
    rounds = json.loads((out / "dagger.json").read_text())["rounds"]
    assert [r["round"] for r in rounds] == [1, 2]
    table = (out / "dagger.md").read_text()
    assert "| 1 | 0.5 |" in table and "| 2 | 0.25 |" in table
    assert PolicySpec.load(out / "pretrained_model").train_seeds[-1] == seeds[-1]
    assert main(["eval", "--policy", str(out), "--episodes", "1"]) == 0


@pytest.mark.slow
def test_the_docs_recipe_runs_as_written(run, tmp_path):
    """docs/policies.md's DAgger block on the tiny run, its sizes shrunk by appended flags."""
    (recipe,) = doc_blocks("bash", "ec2c-gym dagger")
    out = tmp_path / "dagger"
    text = recipe.replace("runs/plugclear-ec2c-mlp-dagger", str(out))
    text = text.replace("runs/plugclear-ec2c-mlp", str(run))
    shrink = {"dagger": ["--rounds", "1", "--episodes", "1", "--steps", "10"]}
    for line in text.strip().splitlines():
        command, *argv = shlex.split(line)
        assert command == "ec2c-gym"
        assert main([*argv, *shrink.get(argv[0], ["--episodes", "1"])]) == 0
    assert "| 1 | 0.5 |" in (out / "dagger.md").read_text()


@pytest.mark.slow
def test_a_finished_run_goes_on_with_more_rounds_and_no_other_change(run, tmp_path, capsys):
    out, flags = tmp_path / "out", ("--episodes", "1")
    assert _dagger(run, out, *flags, "--rounds", "1") == 0
    with pytest.raises(SystemExit) as exit_:
        _dagger(run, out, *flags, "--rounds", "2", "--beta", "0.4", "--resume")
    assert exit_.value.code == 2
    assert "other settings (beta)" in capsys.readouterr().err
    assert _dagger(run, out, *flags, "--rounds", "2", "--resume") == 0
    assert [m["dagger"]["round"] for m in _dagger_meta(out)] == [1, 2]
    assert "| 2 | 0.25 |" in (out / "dagger.md").read_text()
    # Every round validates on the run's own validation episodes, the rollouts all train.
    split = json.loads((run / "split.json").read_text())
    for r in (1, 2):
        assert json.loads((out / "rounds" / f"round-{r}" / "split.json").read_text()) == split


def _frames(out: Path):
    import pandas as pd

    files = sorted((out / "data/data").rglob("*.parquet"))
    return pd.concat(pd.read_parquet(f) for f in files).reset_index(drop=True)


@pytest.mark.slow
@pytest.mark.ray
@pytest.mark.xdist_group("cluster")  # beside test_cluster.py's Ray runtime, on one worker
def test_on_ray_the_aggregate_is_the_local_one(run, tmp_path):
    import ray

    started = not ray.is_initialized()
    flags = ("--rounds", "1", "--episodes", "2")
    try:
        assert _dagger(run, tmp_path / "ray", *flags, "--ray") == 0
    finally:
        if started:
            ray.shutdown()
    assert _dagger(run, tmp_path / "local", *flags) == 0
    ray_meta, local_meta = (load_episode_metadata(tmp_path / k / "data") for k in ("ray", "local"))
    assert ray_meta == local_meta
    a, b = _frames(tmp_path / "ray"), _frames(tmp_path / "local")
    for key in ("action", "observation.state", "observation.environment_state"):
        np.testing.assert_array_equal(np.stack(a[key]), np.stack(b[key]))


@pytest.mark.slow
def test_a_camera_policy_runs_two_rounds_in_one_process(tmp_path):
    """A wrist-camera learner through two rounds: the aggregate's videos grow by a round and
    the second round's check of the aggregate passes (the recorder's spec is not changed by the
    parts it writes: LeRobot fills in each video's encoding on the features it is given)."""
    torch.set_num_threads(1)
    record(PLUG_CLEAR, 2, tmp_path / "demos", cameras=("wrist",), image_size=(32, 32),
           progress=False)  # fmt: skip
    train(tmp_path / "demos", "EC2C", tmp_path / "run", steps=4, eval_every=4, obs="images",
          progress=False)  # fmt: skip
    out = tmp_path / "out"
    assert _dagger(tmp_path / "run", out, "--episodes", "1", "--rounds", "2") == 0
    assert [m["dagger"]["round"] for m in _dagger_meta(out)] == [1, 2]
    info = json.loads((out / "data" / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 4 and "observation.images.wrist" in info["features"]
