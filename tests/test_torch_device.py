"""``--device``: resolved once, a device torch cannot use refused in one line, nothing written;
training's TensorBoard curves."""

from __future__ import annotations

import csv

import pytest

from ec2c_gym.cli import main
from ec2c_gym.envs.registry import PLUG_CLEAR, WIPE

torch = pytest.importorskip("torch", reason="needs the lerobot extra")

from ec2c_gym.torch_device import TORCH_DEVICES, resolve_device  # noqa: E402

AVAILABLE = {"cuda": torch.cuda.is_available(), "mps": torch.backends.mps.is_available()}
MISSING = [name for name, ok in AVAILABLE.items() if not ok]


def test_auto_is_cuda_where_there_is_a_gpu_and_names_resolve_to_themselves():
    assert resolve_device("auto") == ("cuda" if AVAILABLE["cuda"] else "cpu")
    assert resolve_device("cpu") == "cpu"
    for name, ok in AVAILABLE.items():
        if ok:
            assert resolve_device(name) == name
        else:
            with pytest.raises(ValueError, match=f"device {name}"):
                resolve_device(name)
    with pytest.raises(ValueError, match="one of auto, cpu, cuda, mps"):
        resolve_device("tpu")
    assert TORCH_DEVICES == ("auto", "cpu", "cuda", "mps")


COMMANDS = {
    "train": ("train", "--dataset", "{tmp}/none", "--io", "EC2C", "--out", "{tmp}/out"),
    "eval": ("eval", "--policy", "{tmp}/none", "--out", "{tmp}/out"),
    "dagger": ("dagger", "--policy", "{tmp}/none", "--out", "{tmp}/out"),
    "rl": ("rl", "--env", WIPE, "--algo", "ppo", "--out", "{tmp}/out"),
    "reproduce": ("reproduce", "main_results", "--quick", "--out", "{tmp}/out"),
}


@pytest.mark.skipif(not MISSING, reason="this machine has both CUDA and MPS")
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_device_torch_cannot_use_exits_2_in_one_line_and_writes_nothing(
    capsys, tmp_path, command
):
    if command == "rl":
        pytest.importorskip("stable_baselines3", reason="needs the rl extra")
    argv = [a.format(tmp=tmp_path) for a in COMMANDS[command]]
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--device", MISSING[0]])
    assert exit_.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and f"device {MISSING[0]}" in lines[0], lines
    assert not (tmp_path / "out").exists()


@pytest.mark.lerobot
def test_training_writes_its_curves_to_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from ec2c_gym.datasets.record import record
    from ec2c_gym.policies.train import train

    data = tmp_path / "demos"
    record(PLUG_CLEAR, 2, data, progress=False)
    out = tmp_path / "run"
    train(data, "EC2C", out, steps=9, eval_every=3, progress=False, device="cpu")
    board = EventAccumulator(str(out / "tensorboard"))
    board.Reload()
    tags = set(board.Tags()["scalars"])
    assert tags == {"loss/train", "loss/validation", "learning_rate", "steps_per_s"}
    with (out / "loss.csv").open() as f:
        rows = list(csv.DictReader(f))
    logged = board.Scalars("loss/validation")
    assert [e.step for e in logged] == [int(r["step"]) for r in rows] == [3, 6, 9]
    for event, row in zip(logged, rows, strict=True):
        assert event.value == pytest.approx(float(row["val_loss"]), rel=1e-6)
    assert all(e.value > 0 for e in board.Scalars("steps_per_s"))
