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
