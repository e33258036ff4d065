"""Teleoperation datasets: recording to LeRobot datasets (v3) and E2E / E2C / EC2C views.

Needs the optional extra: ``pip install "ec2c-gym[lerobot]"``. The simulation side
(:func:`ec2c_gym.datasets.record.simulate_episode`) needs only ec2c-gym itself.
"""

from ec2c_gym.datasets.record import RecordError, RecordSummary, record, simulate_episode

__all__ = ["RecordError", "RecordSummary", "record", "simulate_episode"]
