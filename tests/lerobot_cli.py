"""The ``lerobot-train`` command line of the tests that run LeRobot's own trainer on a recording."""

from __future__ import annotations

from pathlib import Path


def lerobot_train_command(policy: str, data: Path, out: Path, *extra: str) -> list[str]:
    """``lerobot-train`` of the plugin ``policy`` for 2 steps on the recording ``data``, offline
    on the CPU, writing to ``out``; ``extra`` adds or overrides settings."""
    return [
        "lerobot-train",
        "--policy.discover_packages_path=ec2c_gym.policies",
        f"--policy.type={policy}",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--dataset.repo_id=ec2c/local",
        f"--dataset.root={data}",
        "--dataset.video_backend=pyav",
        "--steps=2",
        "--batch_size=4",
        f"--output_dir={out}",
        "--save_freq=2",
        "--num_workers=0",
        "--wandb.enable=false",
        *extra,
    ]
