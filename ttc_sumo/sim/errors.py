"""The simulation's error, in a module without libsumo: the CLI catches it without importing SUMO."""

from __future__ import annotations


class SimulationError(RuntimeError):
    """SUMO could not be started or driven; the message says what to fix."""
