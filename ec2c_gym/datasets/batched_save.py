"""LeRobot's episode save with its image-embedding pass batched: the same files, sooner.

LeRobot 0.4's ``LeRobotDataset._save_episode_data`` prepares every episode's table for Parquet
with ``embed_images``: a ``datasets`` ``map`` of ``embed_table_storage`` *one row at a time*,
which rebuilds the table's feature schema per row. On this machine that pass took 1.0 s of a
600-frame episode's 1.2 s of writing, state-only or with cameras, whether or not the table has
an image column. :func:`batched_embedding` runs the same function over the table in batches
(``batched=True``): ``embed_table_storage`` takes a table of any length, so the stored bytes are
the same (``tests/test_record_cameras.py`` compares two recordings file by file).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


def _embed_images_batched(dataset: Any) -> Any:
    from datasets.table import embed_table_storage

    fmt = dataset.format
    arrow = dataset.with_format("arrow")
    return arrow.map(embed_table_storage, batched=True).with_format(**fmt)


@contextmanager
def batched_embedding() -> Iterator[None]:
    """Within the block, LeRobot's episode save embeds images in batches; restored after."""
    import lerobot.datasets.lerobot_dataset as module

    original = module.embed_images
    module.embed_images = _embed_images_batched
    try:
        yield
    finally:
        module.embed_images = original
