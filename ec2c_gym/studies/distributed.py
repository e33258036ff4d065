"""A study's work on Ray: every recording, training run and evaluation as a one-CPU Ray task.

The work is done in four waves, each waiting for the one before, since each needs the results
of the last: the recordings, the merged recordings (unions of recordings), the training runs,
the evaluations. A task runs :meth:`Cache.ensure` on its item in the same cache folder, so the
results land where a local run puts them and are the same results: each piece of work is a
function of its settings and seeds alone (torch at one thread, as locally). On a cluster the
``--out`` folder must be shared storage that every worker can write (NFS, a mounted bucket).
Items already cached are not submitted; afterwards :func:`~ec2c_gym.studies.reproduce.reproduce`
reads every cell from the cache as it does after a local run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tqdm import tqdm

from ec2c_gym.cluster import connect, one_thread, remote
from ec2c_gym.studies.cells import Cache, Demos, Policy, Timings, Trial


def _do(root: str, device: str, item: Demos | Policy | Trial) -> Timings:
    """A Ray task: ``item``'s work in the cache at ``root``; returns what it spent."""

    one_thread()
    cache = Cache(root, progress=False, device=device)
    cache.ensure(item)
    return cache.timings


def _waves(trials: list[Trial]) -> list[tuple[str, list[Any]]]:
    policies = list(dict.fromkeys(t.policy for t in trials))
    demos = list(dict.fromkeys(p.demos for p in policies))
    parts = list(dict.fromkeys(part for d in demos for part in d.parts))
    plain = list(dict.fromkeys([*parts, *(d for d in demos if not d.parts)]))
    merged = [d for d in demos if d.parts]
    return [("record", plain), ("merge", merged), ("train", policies), ("evaluate", trials)]


def run_on_ray(cache: Cache, trials: list[Trial], address: str, progress: bool = True) -> None:
    """Does every uncached piece of ``trials``' work on Ray (see the module doc)."""
    ray = connect(address)
    task = remote(ray, _do)
    for name, items in _waves(list(dict.fromkeys(trials))):
        todo = [item for item in items if not cache.has(item)]
        refs = [task.remote(str(Path(cache.root)), cache.device, item) for item in todo]
        for ref in tqdm(refs, desc=f"{name} (Ray)", disable=not progress or not refs):
            cache.timings.merge(ray.get(ref))


__all__ = ["run_on_ray"]
