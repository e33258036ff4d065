"""Teleoperation datasets: recording to LeRobot datasets (v3) and E2E / E2C / EC2C views.

Needs the optional extra: ``pip install "ec2c-gym[lerobot]"``. The simulation side
(:func:`ec2c_gym.datasets.simulate.simulate_episode`) needs only ec2c-gym itself.
"""

from ec2c_gym.datasets.record import RecordError, RecordSummary, load_episode_metadata, record
from ec2c_gym.datasets.simulate import simulate_episode

__all__ = [
    "RecordError",
    "RecordSummary",
    "load_episode_metadata",
    "record",
    "simulate_episode",
]
