"""Shared fixtures: the registered ids and observation modes."""

from __future__ import annotations

import pytest

import ec2c_gym

ENV_IDS = list(ec2c_gym.ENV_SPECS)
OBS_MODES = ["E", "C", "EC"]


@pytest.fixture(params=ENV_IDS)
def env_id(request) -> str:
    return request.param
