"""Record a person's teleoperation (:mod:`ec2c_gym.teleop.live`) into a LeRobot dataset.

:func:`record_teleop` writes the episodes a live session saves through the recorder's own
machinery (:mod:`ec2c_gym.datasets.store`, one crash-safe part per episode, ``resume``, the
merge): the same features and metadata as :func:`ec2c_gym.datasets.record.record`, with
``operator: "LiveOperator"`` and ``operator_settings.human: true`` and the device's name, so
``ec2c-gym train`` takes the dataset alone or merged with scripted recordings
(:func:`ec2c_gym.datasets.merge.merge_recordings`). Seeds run from ``seed`` on (a resume
continues after the last kept one); the session ends after ``episodes`` saved episodes or on
``quit``, whatever has been saved stays.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ec2c_gym.datasets.parts import PartWriter, RecordError, fail, write_kept
from ec2c_gym.datasets.record import RecordSummary, _check_arguments, _settings_and_spec
from ec2c_gym.datasets.record import _writer_spec as writer_spec_of
from ec2c_gym.datasets.simulate import make_env_and_operator
from ec2c_gym.datasets.store import Store
from ec2c_gym.teleop.devices import Device
from ec2c_gym.teleop.live import LiveOperator, teleop_episodes


def record_teleop(
    env_id: str,
    device: Device,
    out: str | Path,
    episodes: int,
    *,
    viewer: Any = True,
    speed: float = 0.15,
    turn: float = 1.0,
    wait_for_start: bool = False,
    cameras: tuple[str, ...] | list[str] = (),
    image_size: tuple[int, int] = (96, 96),
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    resume: bool = False,
    vcodec: str = "libsvtav1",
) -> RecordSummary:
    """Record ``device`` driving ``env_id`` into ``out`` until the dataset holds ``episodes``
    (or the person quits); ``viewer`` as :func:`~ec2c_gym.teleop.live.teleop_episodes` takes it.

    Raises:
        RecordError: a bad request or a refused resume (one line), before anything is written.
    """
    _check_arguments(env_id, episodes, 1, 1, 1, seed, None, cameras, None)
    operator = LiveOperator(device, speed=speed, turn=turn, wait_for_start=wait_for_start)
    settings, spec = _settings_and_spec(
        env_id, True, cameras, image_size, seed, False, None, env_kwargs
    )
    settings["source"] = "teleop"
    writer_spec = writer_spec_of(spec, vcodec)
    store = Store(Path(out), settings, resume)
    try:
        store.recover()
        if store.phase == "complete":
            store.extend()
        env, _ = make_env_and_operator(**spec)

        def close_part(part: PartWriter, next_seed: int) -> None:
            part.finalize()
            store.add_part(part.root, len(part.meta), next_seed)

        session = teleop_episodes(env, operator, store.next_seed(seed), viewer=viewer)
        try:
            kept = write_kept(
                session,
                keep_failures=True,
                new_part=lambda: PartWriter(store.part_path(), writer_spec),
                close_part=close_part,
                wanted=episodes - store.done,
                part_size=1,
            )
        finally:
            session.close()
            env.close()
            device.close()
        summary = RecordSummary(
            Path(out), store.done, len(kept.seeds), kept.tried, kept.successes, kept.seconds
        )
        if store.done:
            store.merge(writer_spec["repo_id"])
        return summary
    except OSError as exc:
        raise fail(f"cannot write {out}: {exc.strerror or exc}; it can be resumed") from None
    finally:
        store.close()


__all__ = ["RecordError", "record_teleop"]
