"""The executors of the experiments by name (``experiment --executor``): one :class:`ExecutorEntry`
per name in the :data:`EXECUTORS` registry.

An executor is what :class:`agents.experiment.Executor` describes (a ``map`` over the runs). The
entries are factories: this module imports neither the executors nor what they need (torch, Ray)
until one is built, so the CLI reads the names from it cheaply. A new executor is one
registration, in your own module: ``EXECUTORS.register("mine", ExecutorEntry("mine", "...", MyExecutor))``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ttc_sumo.registry import Registry

if TYPE_CHECKING:
    from agents.experiment import Executor


@dataclass(frozen=True)
class ExecutorEntry:
    """An executor by name: ``build(**options)`` makes it (options as its class takes them)."""

    name: str
    description: str
    build: Callable[..., Executor]


def _local(**options: Any) -> Executor:
    from agents.experiment import LocalExecutor

    return LocalExecutor(**options)


def _ray(**options: Any) -> Executor:
    from agents.ray_executor import RayExecutor  # Ray itself is imported when it runs

    return RayExecutor(**options)


#: The executors ``experiment --executor`` offers, the default first.
EXECUTORS: Registry[ExecutorEntry] = Registry("executor")
for _entry in (
    ExecutorEntry("local", "a process pool on this machine (agents.experiment.LocalExecutor)", _local),
    ExecutorEntry("ray", "one Ray task per run, here or on a cluster (agents.ray_executor.RayExecutor)", _ray),
):
    EXECUTORS.register(_entry.name, _entry)


def make_executor(name: str, **options: Any) -> Executor:
    """The executor ``name`` built with ``options`` (:class:`~ttc_sumo.registry.UnknownName` if unknown)."""
    return EXECUTORS.get(name).build(**options)
