"""Record a person's teleoperation (:mod:`ec2c_gym.teleop.live`) into a LeRobot dataset.

:func:`teleop_episodes` runs a session and yields its saved episodes; :func:`record_teleop`
writes them through the recorder's own machinery (:mod:`ec2c_gym.datasets.store`, one
crash-safe part per episode, ``resume``, the merge): the features and metadata of
:func:`ec2c_gym.datasets.record.record`, with ``operator: "LiveOperator"``,
``operator_settings.human: true`` and the device's name, so ``ec2c-gym train`` takes the dataset
alone or merged with scripted recordings (:func:`ec2c_gym.datasets.merge.merge_recordings`).
Seeds run from ``seed`` on (a resume continues after the last kept one); the session ends once
the dataset holds ``episodes`` or on ``quit``, and whatever was saved stays.
"""

from __future__ import annotations

from collections.abc import Generator
from pathlib import Path
from typing import Any

import gymnasium as gym

from ec2c_gym.datasets.parts import VCODEC, PartWriter, RecordError, fail, write_kept
from ec2c_gym.datasets.record import (
    RecordSummary,
    check_arguments,
    part_writer_spec,
    settings_and_spec,
)
from ec2c_gym.datasets.simulate import make_env_and_operator, simulate_episode
from ec2c_gym.datasets.store import Store
from ec2c_gym.teleop.devices import Device
from ec2c_gym.teleop.live import EndOnRequest, LiveOperator, Viewer


def teleop_episodes(
    env: gym.Env, operator: LiveOperator, first_seed: int, viewer: Any = True
) -> Generator[tuple[int, dict[str, Any]], None, None]:
    """The saved episodes ``(seed, {"frames", "meta"})`` of a session on ``env``, seeds from
    ``first_seed`` on: ``save`` keeps the episode, ``discard`` drops it, ``reset`` drops it and
    starts the same seed over, ``quit`` drops it and ends the session; an episode that reaches
    the time limit or ends on the task's own terms is kept (its metadata says whether it
    succeeded). ``viewer``: True for :class:`Viewer`, False for none, or a factory
    ``(env, operator) -> Viewer`` (to keep the viewer's frame times)."""
    wrapped = EndOnRequest(env, operator)
    make_viewer = Viewer if viewer is True else viewer
    view = make_viewer(env, operator) if make_viewer else None
    if view is not None:
        operator.idle = view.idle
    try:
        seed = first_seed
        while True:
            episode = simulate_episode(wrapped, operator, seed, watch=view)
            if operator.request in (None, "save"):
                yield seed, episode
            if operator.request == "quit":
                return
            if operator.request != "reset":
                seed += 1
    finally:
        if view is not None:
            view.close()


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
    vcodec: str = VCODEC,
) -> RecordSummary:
    """Record ``device`` driving ``env_id`` into ``out`` until the dataset holds ``episodes``
    (or the person quits); ``viewer`` as :func:`teleop_episodes` takes it.

    Raises:
        RecordError: a bad request or a refused resume (one line), before anything is written.
    """
    check_arguments(env_id, episodes, 1, 1, 1, seed, None, cameras, None)
    operator = LiveOperator(device, speed=speed, turn=turn, wait_for_start=wait_for_start)
    settings, spec = settings_and_spec(
        env_id, True, cameras, image_size, seed, False, None, env_kwargs
    )
    settings["source"] = "teleop"
    part_spec = part_writer_spec(spec, vcodec)
    store = Store(Path(out), settings, resume)
    try:
        store.recover()
        if store.phase == "complete":
            store.extend()
        env, _ = make_env_and_operator(**spec)

        session = teleop_episodes(env, operator, store.next_seed(seed), viewer=viewer)
        try:
            kept = write_kept(
                session,
                keep_failures=True,
                new_part=lambda: PartWriter(store.part_path(), part_spec),
                close_part=store.finish_part,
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
            store.merge(part_spec["repo_id"])
        return summary
    except OSError as exc:
        raise fail(f"cannot write {out}: {exc.strerror or exc}; it can be resumed") from None
    finally:
        store.close()


__all__ = ["RecordError", "record_teleop", "teleop_episodes"]
