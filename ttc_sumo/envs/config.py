"""The environment's options as one frozen, validated model (:class:`EnvConfig`).

The env takes it, :class:`agents.train.TrainConfig` nests it, trace headers store it and
the CLI builds it from its flags; a new option (a new safety layer, say) is one field here.
It holds what changes the episodes' dynamics or observations, not how they are watched
(sumo-gui, rendering, output files are arguments of the env itself).
"""

from __future__ import annotations

from typing import Any, Literal

from gymnasium import spaces
from pydantic import BaseModel, ConfigDict, Field, model_validator

ObsType = Literal["kinematic", "ttc", "ttc_goal"]
AvDriver = Literal["policy", "sumo"]
SafetyName = Literal["none", "scs", "scs-brake", "sumo", "shield"]
ResetMode = Literal["reload", "fast"]
#: Safety layers that wrap the paper's safety check system.
SCS_LAYERS = ("scs", "scs-brake")

_BRAKE_NEEDS_SCS = (
    "scs_brake extends the built-in safety check: set scs=True (--scs) or drop scs_brake "
    "(a custom safety layer: pass SafetyCheck(brake=True) as safety instead)"
)


def legacy_safety(data: dict[str, Any]) -> dict[str, Any]:
    """Map the flat ``scs`` / ``scs_brake`` booleans (env keywords, traces and training
    configs written before :class:`EnvConfig`) to ``safety``; other keys pass through."""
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


class EnvConfig(BaseModel):
    """What defines an episode's dynamics and the AVs' observations.

    Attributes:
        obs: ``"kinematic"`` (the paper's 16 x 5 baseline), ``"ttc"`` (the 3 x 3 x 10 TTC grid)
            or ``"ttc_goal"`` (the TTC grid plus route features; see :mod:`ttc_sumo.observations`).
        av_driver: ``"policy"`` (actions drive the AVs, SUMO's safety off) or ``"sumo"``
            (SUMO's Krauss/LC2013 drive them with safety on: the rule-based baseline).
        safety: the safety layer between the policy and SUMO (see :mod:`ttc_sumo.safety.base`):
            ``"none"``, ``"scs"`` (the paper's safety check system), ``"scs-brake"`` (the
            SCS that may also brake to a standstill; not in the paper), ``"shield"`` (the
            fail-safe shield, :mod:`ttc_sumo.safety.shield`) or ``"sumo"`` (SUMO's own safety for
            the AVs). The flat booleans ``scs`` / ``scs_brake`` are accepted as input and
            mapped to ``none`` / ``scs`` / ``scs-brake``.
        ttc_threshold: SCS threshold (s): an AV whose TTC is below it is re-examined.
        ttc_horizon, ttc_bin_width: TTC look-ahead and bin width (s) of the TTC
            observation and the SCS.
        reset: how ``reset`` starts an episode. ``"reload"`` (default, every committed
            result): SUMO reloads the network with a seed drawn from the episode's seed, so
            ``reset(seed=s)`` gives the same episode in any process and at any point of a
            run. ``"fast"``: SUMO stays loaded and the vehicles are replaced (~1 ms instead
            of ~6); the start state is the same as with ``"reload"`` for every seed, but
            SUMO's own random streams (the background drivers' dawdling, speed factors) go
            on from the previous episode. The same sequence of seeds and actions then gives
            the same episodes in any process, and an env's first episode equals the reload
            one; a later episode alone is not reproducible by its seed. SUMO has no cheaper
            way to reseed a loaded simulation (docs/env.md, "Fast reset").
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    obs: ObsType = "kinematic"
    av_driver: AvDriver = "policy"
    safety: SafetyName = "none"
    ttc_threshold: float = Field(3.0, gt=0)
    ttc_horizon: float = Field(10.0, gt=0)
    ttc_bin_width: float = Field(1.0, gt=0)
    reset: ResetMode = "reload"

    @model_validator(mode="before")
    @classmethod
    def _legacy_flags(cls, data: Any) -> Any:
        return legacy_safety(data) if isinstance(data, dict) else data

    @model_validator(mode="after")
    def _consistent(self) -> EnvConfig:
        if round(self.ttc_horizon / self.ttc_bin_width) < 1:
            raise ValueError(f"ttc_horizon {self.ttc_horizon} must be at least one ttc_bin_width {self.ttc_bin_width}")
        if self.safety != "none" and self.av_driver == "sumo":
            raise ValueError(
                f"safety {self.safety!r} acts on the policy's actions; "
                "it cannot wrap av_driver='sumo' (use safety='none')"
            )
        return self

    @property
    def scs(self) -> bool:
        """Whether the paper's safety check system wraps the actions."""
        return self.safety in SCS_LAYERS

    @property
    def scs_brake(self) -> bool:
        """Whether the SCS may also choose the safety-only BRAKE."""
        return self.safety == "scs-brake"

    def observation_space(self) -> spaces.Box:
        """The observation space of one AV (no SUMO needed)."""
        from ttc_sumo.observations import observation_space

        return observation_space(self)

    def describe_safety(self) -> str:
        """One word for logs and tables: ``scs(threshold=3.0)``, ``scs(threshold=3.0, brake)``,
        ``no-scs``, ``shield``, ``sumo-safety``."""
        if self.scs:
            return f"scs(threshold={self.ttc_threshold}{', brake' if self.scs_brake else ''})"
        return {"none": "no-scs", "sumo": "sumo-safety"}.get(self.safety, self.safety)
