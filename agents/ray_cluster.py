"""Joining or starting Ray, for :mod:`agents.ray_executor` (runs as tasks) and
:mod:`agents.ray_workers` (a run's SUMO workers as actors). Ray is imported only when called."""

from __future__ import annotations

import os
from typing import Any


def start_ray(address: str | None = None, num_cpus: int | None = None) -> tuple[Any, bool]:
    """Ray, initialised: the running session if there is one, else the cluster at ``address``,
    else a new local instance of its own with ``num_cpus`` (default: all of this machine's), even
    when another Ray runs on the machine (``ray.init()`` would join that one, or ``RAY_ADDRESS``). Returns the
    module and whether this call started it (and should shut it down)."""
    try:
        import ray
    except ImportError:
        raise RuntimeError('Ray is not installed: pip install -e ".[ray]"') from None
    if ray.is_initialized():
        return ray, False
    if address is None:  # our own instance: never join a cluster (or RAY_ADDRESS) found on the machine
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count(), include_dashboard=False, log_to_driver=False)
        return ray, True
    try:
        ray.init(address=address, log_to_driver=False)
    except ConnectionError as exc:
        raise ValueError(
            f"cannot join the Ray cluster at {address!r} ({exc}); start it with `ray start --head` "
            "or drop the address to run on this machine"
        ) from None
    return ray, True
