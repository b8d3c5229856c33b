"""Safety layers between the policy and SUMO, by name in :data:`SAFETY_LAYERS` (``--safety``).

:mod:`~ttc_sumo.safety.base` (protocols, results, the registry), :mod:`~ttc_sumo.safety.scs`
(the paper's SCS), :mod:`~ttc_sumo.safety.sumo_safety` (SUMO's own), :mod:`~ttc_sumo.safety.shield`
(the fail-safe shield), :mod:`~ttc_sumo.safety.supervision` (a layer's work between decisions).
"""

from __future__ import annotations

from ttc_sumo.safety import scs, shield, sumo_safety
from ttc_sumo.safety.base import (
    SAFETY_LAYERS,
    LayerContext,
    MaskingLayer,
    Replacement,
    SafetyLayer,
    SafetyLayerType,
    SafetyResult,
    SafetySettings,
    StepView,
    Supervisor,
    SupervisorStep,
)

__all__ = [
    "SAFETY_LAYERS",
    "LayerContext",
    "MaskingLayer",
    "Replacement",
    "SafetyLayer",
    "SafetyLayerType",
    "SafetyResult",
    "SafetySettings",
    "StepView",
    "Supervisor",
    "SupervisorStep",
    "scs",
    "shield",
    "sumo_safety",
]
