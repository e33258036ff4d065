"""The tools that diagnose a learned policy's closed-loop episodes, on a tiny checkpoint:
``tools/inpaint_pull.py`` and ``tools/input_range.py`` (docs/policies.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import run_script

from ec2c_gym.envs.registry import CONVEYOR_SORT


@pytest.fixture(scope="module")
def tiny_inpaint_run(tmp_path_factory):
    """A ConveyorSort EC2C run trained for 10 steps with committed prefixes, on 2 episodes."""
    from ec2c_gym.datasets.record import record
    from ec2c_gym.policies.train import train

    root = tmp_path_factory.mktemp("tiny_inpaint")
    record(CONVEYOR_SORT, 2, root / "data", progress=False)
    train(root / "data", "EC2C", root / "run", steps=10, eval_every=10, inpaint=True,
          progress=False)  # fmt: skip
    return root / "run"


def test_the_inpaint_pull_script_compares_the_prefixed_chunk_with_the_own_plan(
    tiny_inpaint_run, tmp_path
):
    """tools/inpaint_pull.py on a tiny inpainting checkpoint: one latency, one episode; the
    committed length is the latency's (0.1 s: 6 ticks, 2 model steps) and every distance is
    finite; a folder that is no training run is a usage error."""
    out = tmp_path / "pull.json"
    args = ["--episodes", "1", "--latencies", "0.1", "--json", str(out)]
    proc = run_script("tools/inpaint_pull.py", str(tiny_inpaint_run), *args)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (row,) = json.loads(out.read_text())
    assert row["k"] == 2 and row["episodes"] == 1
    assert all(np.isfinite(row[k]) for k in ("prefix_end_mm", "first_free_mm", "later_mm"))
    bad = run_script("tools/inpaint_pull.py", str(tmp_path))
    assert bad.returncode == 2 and "not a training run" in bad.stderr


def test_the_input_range_script_reports_the_normalised_inputs(tiny_inpaint_run, tmp_path):
    """tools/input_range.py: the inputs named from the recording (E_... and C_... for the EC
    state), magnitudes in standard deviations; a shift that moves the inputs (a heavy
    payload on the wrist) moves the state's largest; bad keywords are a usage error."""

    def run(kwargs: str) -> dict:
        out = tmp_path / "range.json"
        proc = run_script("tools/input_range.py", str(tiny_inpaint_run), "--episodes", "1",
                       "--env-kwargs", kwargs, "--json", str(out))  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-2000:]
        return json.loads(out.read_text())

    nominal = run("{}")
    state = nominal["observation.state"]
    assert 0 < state["p99"] <= state["max"]
    assert all(name.split("_")[0] in ("E", "C") for name, _ in state["top"])
    assert "observation.environment_state" in nominal
    heavy = run('{"payload_mass": 1.0}')
    assert heavy["observation.state"]["max"] != state["max"]
    for args, says in (
        (["--env-kwargs", "[1]"], "JSON object"),
        (["--env-kwargs", '{"obs_history": 3}'], "observation keywords"),
        (["--mode", "fast"], "--mode must be one of"),
    ):
        bad = run_script("tools/input_range.py", str(tiny_inpaint_run), *args)
        assert bad.returncode == 2 and says in bad.stderr, bad.stderr


def test_the_loss_by_phase_script_splits_the_validation_episodes(tiny_inpaint_run, tmp_path):
    """tools/loss_by_phase.py: every window of the run's validation episode falls in exactly
    one phase, each phase's loss is finite (the committed-prefix path included), a phase past
    the episode's end is empty, and a folder that is no run or bad edges are usage errors."""
    data = tiny_inpaint_run.parent / "data"
    (val,) = json.loads((tiny_inpaint_run / "split.json").read_text())["validation_episodes"]
    metas = [json.loads(line) for line in (data / "meta" / "ec2c_episodes.jsonl").open()]
    n = metas[val]["steps"]
    proc = run_script("tools/loss_by_phase.py", str(tiny_inpaint_run), "--dataset", str(data),
                      "--edges", f"1,20,{n + 5}")  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [line for line in proc.stdout.splitlines() if line.startswith("frames ")]
    windows = [int(line.split(": ")[1].split(" windows")[0]) for line in rows]
    losses = [float(line.rsplit("loss ", 1)[1]) for line in rows]
    assert windows[0] == 1 and windows[-1] == 0 and sum(windows) == n
    assert all(np.isfinite(x) and x >= 0 for x in losses[:-1])
    for args in ([str(tmp_path), "--dataset", str(data)],
                 [str(tiny_inpaint_run), "--dataset", str(data), "--edges", "0,5"]):  # fmt: skip
        bad = run_script("tools/loss_by_phase.py", *args)
        assert bad.returncode == 2 and "error:" in bad.stderr.strip().splitlines()[-1]


def test_the_camera_sight_script_finds_when_a_point_enters_a_camera_s_view(tmp_path):
    """tools/camera_sight.py on one recorded PlugClear episode: the head camera has the holes
    in view from the first frame to the last; the wrist camera, looking down at the plug in
    its holder, only later; a site the scene lacks and an episode the recording lacks are
    usage errors."""
    from ec2c_gym.datasets.record import record
    from ec2c_gym.envs.registry import PLUG_CLEAR

    record(PLUG_CLEAR, 1, tmp_path / "data", progress=False)
    sites = ["--sites", "hole_neg_x,hole_pos_x", "--episodes", "0"]

    def run(camera: str) -> tuple[int, float]:
        proc = run_script("tools/camera_sight.py", str(tmp_path / "data"), "--camera", camera,
                          *sites)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-2000:]
        line = next(x for x in proc.stdout.splitlines() if x.startswith("episode 0"))
        first = line.split("first in view ")[1].split(",")[0]
        return int(first), float(line.rsplit("share ", 1)[1])

    assert run("head") == (0, 1.0)
    first, share = run("wrist")
    assert first > 0 and 0.0 < share < 1.0
    for args in (["--sites", "no_such_site"], ["--sites", "hole_neg_x", "--episodes", "3"]):
        bad = run_script("tools/camera_sight.py", str(tmp_path / "data"), *args)
        assert bad.returncode == 2 and "error:" in bad.stderr.strip().splitlines()[-1]
