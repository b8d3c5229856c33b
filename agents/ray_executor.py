"""Experiments on Ray: one training run per Ray task, each in a fresh worker process.

:class:`RayExecutor` implements :class:`agents.experiment.Executor`. libsumo runs one
simulation per process and is not thread-safe, so every run is a task with ``max_calls=1``
(its worker process exits after it) and ``--cpus-per-run`` CPUs (default 1). A run whose
worker dies (node lost, OOM, killed) is retried up to ``max_retries`` times by Ray; one that
still fails, or raises, is reported in :attr:`RayExecutor.failed` (and by the CLI in
``<results>/<experiment>_failed.csv`` and its exit code), never dropped. Finished runs are
skipped and interrupted ones resume from their checkpoints, as with the local executor.

On a real cluster the runs directory must be storage every node and the driver share (NFS,
a mounted bucket): a run writes its directory where it runs, and the driver builds the tables
from it. A run that finished on a node whose directory the driver cannot see is an error that
says so. Ray is an optional dependency (``pip install -e ".[ray]"``), imported only here.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from agents.experiment import RunSpec
from agents.ray_cluster import start_ray

log = logging.getLogger(__name__)


class RunNotVisibleError(ValueError):
    """A run finished on a node but the driver cannot see its directory (a configuration
    error: the runs directory is not shared)."""


def _remote_run(fn: Callable[[RunSpec], dict], spec: RunSpec) -> dict[str, Any]:
    """What a Ray worker runs: the training, plus where it ran (for the driver's checks)."""
    import ray
    import torch

    torch.set_num_threads(1)
    result = dict(fn(spec))
    result["_node"] = socket.gethostname()
    result["_node_id"] = ray.get_runtime_context().get_node_id()  # two nodes may share a host
    result["_pid"] = os.getpid()
    return result


class RayExecutor:
    """Runs each :class:`RunSpec` as one Ray task (see the module docstring).

    Args:
        address: ``None`` starts a local Ray instance sized to this machine (and stops it
            afterwards); ``"auto"`` or ``"HOST:PORT"`` joins a running cluster.
        cpus_per_run: CPUs Ray reserves for each run.
        max_retries: how often Ray restarts a run whose worker process died.
        num_cpus: CPUs of the local instance (default: all of this machine's); ignored with
            ``address``.
        progress: show a bar over the runs (done / running / failed).
    """

    def __init__(
        self,
        address: str | None = None,
        cpus_per_run: float = 1.0,
        max_retries: int = 2,
        num_cpus: int | None = None,
        progress: bool = True,
    ) -> None:
        if cpus_per_run <= 0:
            raise ValueError(f"cpus_per_run must be > 0, got {cpus_per_run}")
        if max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {max_retries}")
        self.address = address
        self.cpus_per_run = cpus_per_run
        self.max_retries = max_retries
        self.num_cpus = num_cpus
        self.progress = progress
        self.failed: list[tuple[str, str]] = []

    def map(self, fn: Callable[[RunSpec], dict], specs: Iterable[RunSpec]) -> list[dict]:
        specs = list(specs)
        self.failed = []
        if not specs:
            return []
        ray, started = start_ray(self.address, self.num_cpus)
        try:
            remote = ray.remote(num_cpus=self.cpus_per_run, max_calls=1, max_retries=self.max_retries)(_remote_run)
            refs = {remote.remote(fn, s): s for s in specs}
            results = self._gather(ray, refs)
        except KeyboardInterrupt:
            # each running training gets a KeyboardInterrupt, saves its checkpoint and ends
            for ref in refs:
                ray.cancel(ref, force=False)
            raise
        finally:
            if started:
                ray.shutdown()
        return [results[s.name] for s in specs if s.name in results]

    def _gather(self, ray, refs: dict) -> dict[str, dict]:
        from tqdm.auto import tqdm

        results: dict[str, dict] = {}
        pending = list(refs)
        bar = tqdm(total=len(refs), unit="run", disable=not self.progress)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                spec = refs[done[0]]
                try:
                    result = ray.get(done[0])
                except ray.exceptions.RayError as exc:
                    reason = _reason(exc)
                    self.failed.append((spec.name, reason))
                    log.error("%s failed after %d retries: %s", spec.name, self.max_retries, reason)
                else:
                    _check_visible(spec, result)
                    results[spec.name] = result
                    _log_final(spec.name, result)
                bar.update(1)
                bar.set_postfix(done=len(results), running=len(pending), failed=len(self.failed))
        finally:
            bar.close()
        return results


def _reason(exc: Exception) -> str:
    """One line for a failed run: the error type and its first message line."""
    text = str(getattr(exc, "cause", None) or exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[-1] if text else ''}"[:300]


def _check_visible(spec: RunSpec, result: dict[str, Any]) -> None:
    if not (Path(spec.out) / "done.json").exists():
        raise RunNotVisibleError(
            f"{spec.name} finished on node {result.get('_node')} but its directory {spec.out} is not visible "
            "to the driver: --runs must be on storage shared by every node and the driver (e.g. NFS), "
            "at the same path"
        )


def _log_final(name: str, result: dict[str, Any]) -> None:
    m = result.get("final", {})
    if m:
        log.info(
            "%s done: arrivals %.2f, crashed AVs %.2f, missed %.2f, %.1f m/s",
            name,
            m.get("arrivals", float("nan")),
            m.get("collisions", float("nan")),
            m.get("missed", float("nan")),
            m.get("mean_speed", float("nan")),
        )
