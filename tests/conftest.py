"""Shared fixtures (the registered ids and observation modes) and the extras' markers.

A test marked ``lerobot``, ``rl`` or ``ray`` needs that extra; it is skipped, saying so, when
the extra is not installed. ``slow`` marks what the development loop (``-m "not slow"``) leaves
out: studies' quick recipes, training, soaks, scale-out, success rates over many episodes.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ec2c_gym

#: Each extra's marker and the module that shows it is installed.
EXTRAS = {"lerobot": "lerobot", "rl": "stable_baselines3", "ray": "ray"}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    missing = [m for m, module in EXTRAS.items() if importlib.util.find_spec(module) is None]
    for item in items:
        for marker in missing:
            if item.get_closest_marker(marker) is not None:
                reason = f'needs the {marker} extra: pip install "ec2c-gym[{marker}]"'
                item.add_marker(pytest.mark.skip(reason=reason))


ENV_IDS = list(ec2c_gym.REGISTRY)
OBS_MODES = ["E", "C", "EC"]


@pytest.fixture(params=ENV_IDS)
def env_id(request) -> str:
    return request.param


def pose_noise(rng, n_arms: int, pos: float, rot: float, grip: float = 0.0) -> np.ndarray:
    """Gaussian noise on a command of ``n_arms`` 7-D poses (m, rad, m standard deviations)."""
    return np.concatenate(
        [
            np.r_[rng.normal(0, pos, 3), rng.normal(0, rot, 3), rng.normal(0, grip)]
            for _ in range(n_arms)
        ]
    )


def run_script(path: str, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """``python <path> *args`` (``path`` from the checkout's root, ``tools/x.py``) as a user
    runs it, its output captured as text."""
    script = Path(__file__).parents[1] / path
    cmd = [sys.executable, str(script), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
