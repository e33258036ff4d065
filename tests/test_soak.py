"""The soak's short form (CI): uniform-random, adversarial and smooth-random actions on every
id; what must never happen does not (the full run, 10^6 steps per task, is
``python benchmarks/soak.py``)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "soak.py"


@pytest.fixture(scope="module")
def soak():
    spec = importlib.util.spec_from_file_location("soak", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["soak"] = module  # its dataclasses resolve their module by name
    spec.loader.exec_module(module)
    return module


def test_short_soak_counts_nothing_that_must_not_happen(soak, capsys):
    cells = soak.main(
        ["--steps", "6000", "--seconds", "1.1", "--num-envs", "8", "--threads", "1", "--quiet"]
    )
    print(capsys.readouterr().out)
    assert len(cells) == 18 and all(c.steps > 0 for c in cells)
    for c in cells:
        where = f"{c.env_id} {c.driver}"
        assert c.exceptions == 0, (where, c.first_exception)
        assert c.non_finite == 0, where
        assert c.out_of_space == 0, (where, c.out_of_space_keys)
        assert c.unstable == 0, where
        assert c.flung == 0, (where, c.max_object_speed)
        assert c.successes == 0, where
        assert c.finger_range[0] > -0.02 and c.finger_range[1] < 0.064, (where, c.finger_range)
