"""The one place where old spellings are read: files written before today's schema.

Trace headers (``ttc-sumo-trace/1``) and training configs (``config.json`` of runs before
:class:`~ttc_sumo.envs.config.EnvConfig`, many committed under ``results/runs/``) spelled the safety
layer as the flat booleans ``scs`` / ``scs_brake``. Readers of those files pass their env options
through :func:`migrate_env_options`; the public API (``EnvConfig``, the env, the CLI) knows only
``safety``.
"""

from __future__ import annotations

from typing import Any

_BRAKE_NEEDS_SCS = "scs_brake extends the safety check: a saved config with scs_brake needs scs too"


def migrate_env_options(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with the flat ``scs`` / ``scs_brake`` booleans mapped to ``safety``
    (``none`` / ``scs`` / ``scs-brake``); other keys pass through."""
    if "scs" not in data and "scs_brake" not in data:
        return data
    data = dict(data)
    scs, brake = bool(data.pop("scs", False)), bool(data.pop("scs_brake", False))
    if brake and not scs:
        raise ValueError(_BRAKE_NEEDS_SCS)
    name = "scs-brake" if brake else "scs" if scs else "none"
    if data.get("safety", name) != name:
        raise ValueError(f"safety={data['safety']!r} contradicts scs={scs}, scs_brake={brake}: give only one")
    data["safety"] = name
    return data
