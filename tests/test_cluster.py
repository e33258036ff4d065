"""Ray scale-out on a local runtime started here: results identical to local runs, retries."""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import pytest
from cli_run import run_cli

pytest.importorskip("ray", reason="needs the ray extra")
pytest.importorskip("lerobot", reason="needs the lerobot extra")
import pyarrow.parquet as pq

from ec2c_gym.envs.registry import PLUG_CLEAR

pytestmark = [
    pytest.mark.ray,
    pytest.mark.lerobot,
    pytest.mark.slow,
    pytest.mark.xdist_group("ray"),
]

ENV = PLUG_CLEAR


@pytest.fixture(scope="module")
def ray_runtime():
    """A local Ray runtime: 2 CPUs, no dashboard, no usage stats; shut down after the module."""
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def _dataset(root: Path) -> tuple[list, str]:
    """The frames of every data file, in order, and the episode metadata."""
    tables = [pq.read_table(f).to_pylist() for f in sorted((root / "data").rglob("*.parquet"))]
    return tables, (root / "meta" / "ec2c_episodes.jsonl").read_text()


def test_a_ray_recording_equals_the_local_one(tmp_path, ray_runtime):
    from ec2c_gym.datasets.record import record

    local = record(ENV, 6, tmp_path / "local", part_size=4, progress=False)
    remote = record(ENV, 6, tmp_path / "ray", part_size=4, ray="local", progress=False)
    assert remote.seeds == local.seeds and len(local.seeds) == 6
    assert _dataset(tmp_path / "ray") == _dataset(tmp_path / "local")


def test_a_killed_worker_is_retried_and_loses_nothing(tmp_path, ray_runtime):
    import psutil

    from ec2c_gym.datasets.record import record

    killed: list[int] = []
    done = threading.Event()

    def kill_one_simulating_worker() -> None:
        while not done.is_set() and not killed:
            for proc in psutil.process_iter(["pid", "cmdline"]):
                if "record_block" in " ".join(proc.info["cmdline"] or []):
                    proc.kill()
                    killed.append(proc.info["pid"])
                    break
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one_simulating_worker)
    killer.start()
    try:
        remote = record(ENV, 8, tmp_path / "ray", part_size=4, ray="local", progress=False)
    finally:
        done.set()
        killer.join()
    assert killed, "no worker was caught simulating"
    local = record(ENV, 8, tmp_path / "local", part_size=4, progress=False)
    assert remote.seeds == local.seeds
    assert _dataset(tmp_path / "ray") == _dataset(tmp_path / "local")


def test_a_ray_recording_interrupted_after_a_part_resumes_exactly(
    tmp_path, ray_runtime, monkeypatch
):
    """The driver fails right after listing its second part, with later blocks written or in
    flight; resuming (on Ray) gives the local dataset: nothing lost, nothing twice."""
    from ec2c_gym.datasets import store as store_module
    from ec2c_gym.datasets.record import record

    class Injected(RuntimeError):
        pass

    listed = {"n": 0}

    def transition(at: str) -> None:
        if at == "part-listed":
            listed["n"] += 1
            if listed["n"] == 2:
                raise Injected(at)

    monkeypatch.setattr(store_module, "_transition", transition)
    with pytest.raises(Injected):
        record(ENV, 25, tmp_path / "ray", ray="local", progress=False)
    monkeypatch.undo()
    resumed = record(ENV, 25, tmp_path / "ray", ray="local", resume=True, progress=False)
    assert resumed.new_episodes < 25  # the listed parts were kept
    record(ENV, 25, tmp_path / "local", progress=False)
    assert _dataset(tmp_path / "ray") == _dataset(tmp_path / "local")


def test_a_ray_evaluation_equals_the_local_one(tmp_path, ray_runtime):
    from ec2c_gym.datasets.record import record
    from ec2c_gym.policies.evaluate import evaluate
    from ec2c_gym.policies.train import train

    record(ENV, 3, tmp_path / "data", progress=False)
    train(tmp_path / "data", "EC2C", tmp_path / "run", steps=20, eval_every=10, progress=False)
    kwargs = {"episodes": 7, "mode": "naive_async", "progress": False}
    local = evaluate(tmp_path / "run", out=tmp_path / "local", **kwargs)
    remote = evaluate(tmp_path / "run", out=tmp_path / "ray", ray="local", **kwargs)
    assert remote == local  # every field: rates, jerk, jumps, each episode's report
    assert json.loads((tmp_path / "ray" / "eval.json").read_text()) == json.loads(
        (tmp_path / "local" / "eval.json").read_text()
    )


def test_a_reproduction_on_ray_equals_the_local_one(tmp_path, ray_runtime):
    from ec2c_gym.studies import reproduce

    local = reproduce("horizon_ablation", tmp_path / "local", quick=True, progress=False)
    remote = reproduce(
        "horizon_ablation", tmp_path / "ray", quick=True, ray="local", progress=False
    )
    assert remote.cells == local.cells
    evals = {}
    for side in ("local", "ray"):
        for path in sorted((tmp_path / side / "runs").rglob("eval.json")):
            summary = json.loads(path.read_text())
            summary.pop("policy")  # the folder differs, nothing else may
            evals.setdefault(path.relative_to(tmp_path / side), []).append(summary)
    assert len(evals) == 6 and all(a == b for a, b in evals.values())


@pytest.mark.parametrize(
    "args",
    [
        ("record", "--env", ENV, "--episodes", "1", "--out", "x", "--ray", "nonsense"),
        ("record", "--env", ENV, "--episodes", "1", "--out", "x", "--ray", "127.0.0.1:1"),
        ("eval", "--policy", "x", "--ray", "ray://127.0.0.1:99999"),
        ("reproduce", "horizon_ablation", "--quick", "--ray", "127.0.0.1:1"),
    ],
)
def test_bad_addresses_exit_2_with_one_line(tmp_path, args):
    proc = run_cli(*args, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Ray" in lines[0], lines
    assert not (tmp_path / "x").exists()


def test_the_readme_ray_recipes_run_as_written(tmp_path):
    """The Ray block of docs/ray.md, each command on its own local runtime, sizes shrunk."""
    import shlex

    from readme_blocks import doc_blocks

    (block,) = doc_blocks("bash", "--ray")
    lines = block.strip().splitlines()
    shrink = {"record": ["--episodes", "3"], "eval": ["--episodes", "3"], "reproduce": ["--quick"]}
    for line in lines:
        argv = shlex.split(line)
        assert argv[0] == "ec2c-gym" and "--ray" in argv, line
        if argv[1] == "eval":  # the policy it names, trained on the recording above
            train = ["train", "--dataset", "data/plugclear-ray", "--io", "EC2C", "--steps", "20"]
            train += ["--out", argv[argv.index("--policy") + 1]]
            _cli(tmp_path, *train)
        _cli(tmp_path, *argv[1:], *shrink[argv[1]])
    assert (tmp_path / "runs/plugclear-ec2c-mlp/eval-ray/eval.json").is_file()
    assert (tmp_path / "reproduce_out/horizon_ablation.md").is_file()


def _cli(cwd: Path, *args: str) -> None:
    proc = run_cli(*args, cwd=cwd, timeout=900)
    assert proc.returncode == 0, (args, proc.stderr[-2000:])
