"""Ray as the scale-out engine: connecting, and the remote functions the commands submit.

``--ray`` (no address) starts a local Ray runtime sized to this machine; ``--ray ADDRESS``
joins an existing cluster (``HOST:PORT`` of its head, as ``ray start --head`` prints it,
``ray://HOST:PORT`` for Ray Client, or ``auto`` for the cluster this machine belongs to).
Ray is imported only here, only when asked for (the ``ray`` extra).

The address is checked before Ray sees it: a malformed one, or a head that refuses or does not
answer a TCP connection within :data:`CONNECT_TIMEOUT_S`, raises :class:`ClusterError` at once
(Ray itself retries an unreachable head for minutes).

Work is submitted as Ray tasks of one CPU each (``num_cpus=1``; torch is set to one thread in
the task), retried up to :data:`MAX_RETRIES` times when a worker dies (Ray's ``max_retries``:
a lost worker's block is simulated again from its seeds, so the result is unchanged). Every
task is a pure function of its arguments and seeds, so results equal a local run's.
"""

from __future__ import annotations

import os
import re
import socket
from collections.abc import Iterator
from typing import Any

#: Seconds to wait for the head's TCP port before giving up on an address.
CONNECT_TIMEOUT_S = 5.0
#: Retries of a task whose worker died (Ray's ``max_retries``).
MAX_RETRIES = 3
#: The value of ``--ray`` without an address: a local runtime.
LOCAL = "local"

_ADDRESS = re.compile(r"^(ray://)?(?P<host>[A-Za-z0-9.\-]+|\[[0-9A-Fa-f:]+\]):(?P<port>\d{1,5})$")


class ClusterError(ValueError):
    """Ray cannot be used as asked: it is not installed, or the address is bad or unreachable."""


def check(address: str | None) -> None:
    """Raises :class:`ClusterError` unless Ray is installed and ``address`` is usable (a local
    runtime, or a well-formed address whose head answers); starts nothing."""
    try:
        import ray  # noqa: F401
    except ImportError:
        raise ClusterError("Ray is not installed: pip install -e '.[ray]'") from None
    if address in (None, LOCAL, "auto"):
        return
    match = _ADDRESS.match(address)
    if match is None or not 0 < int(match["port"]) < 65536:
        raise ClusterError(
            f"bad Ray address {address!r}: expected HOST:PORT, ray://HOST:PORT or auto"
        )
    host = match["host"].strip("[]")
    try:
        with socket.create_connection((host, int(match["port"])), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ClusterError(f"cannot reach the Ray head at {address}: {reason}") from None


def connect(address: str | None = LOCAL, num_cpus: int | None = None) -> Any:
    """Connects to Ray (``LOCAL``/``None``: a local runtime of ``num_cpus`` CPUs, default all)
    and returns the ``ray`` module. Already connected: returns it as it is."""
    check(address)
    import ray

    if ray.is_initialized():
        return ray
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if address in (None, LOCAL):
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
        return ray
    try:
        ray.init(address=address, log_to_driver=False)
    except (ConnectionError, ValueError, RuntimeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ClusterError(f"cannot join the Ray cluster at {address}: {first}") from None
    return ray


def cpus(ray: Any) -> int:
    """The cluster's CPUs (at least 1)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def one_thread() -> None:
    """One thread in a worker process (a Ray task, a recording pool worker): one CPU each, and
    one thread beside another worker is faster than two.

    Torch gets one thread, and Mesa's software rasteriser (llvmpipe) renders on the calling
    thread (``LP_NUM_THREADS=0`` unless set; read when the process makes its first GL
    context): at policy-camera sizes its worker threads cost more than they save (a 96 x 96
    frame: 2.2 ms against 2.8 ms with its default threads, ``benchmarks/bench_vector.py``).
    """
    os.environ.setdefault("LP_NUM_THREADS", "0")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - a recording task does not need torch
        pass


def remote(ray: Any, fn: Any) -> Any:
    """``fn`` as a one-CPU Ray task retried when its worker dies."""
    return ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(fn)


def in_blocks(ray: Any, fn: Any, seeds: list[int], size: int, *args: Any) -> Iterator[Any]:
    """``fn(*args, block)`` as one Ray task a block of ``size`` seeds, all submitted at once;
    yields each block's result in seed order as it is fetched."""
    task = remote(ray, fn)
    blocks = [seeds[i : i + size] for i in range(0, len(seeds), size)]
    refs = [task.remote(*args, block) for block in blocks]
    for ref in refs:
        yield ray.get(ref)


__all__ = [
    "CONNECT_TIMEOUT_S",
    "LOCAL",
    "MAX_RETRIES",
    "ClusterError",
    "check",
    "connect",
    "cpus",
    "in_blocks",
    "one_thread",
    "remote",
]
