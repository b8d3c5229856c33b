"""The environment's options as one frozen, validated model (:class:`EnvConfig`).

The env takes it, :class:`agents.train.TrainConfig` nests it, trace headers store it and
the CLI builds its flags from it; a new option is one field here. It holds what changes the
episodes' dynamics or observations, not how they are watched (sumo-gui, rendering, output
files are arguments of the env itself). ``obs`` and ``safety`` are names of the registries
:data:`~ttc_sumo.observations.OBSERVATIONS` and :data:`~ttc_sumo.safety.SAFETY_LAYERS`.
"""

from __future__ import annotations

from typing import Any, Literal

from gymnasium import spaces
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, ValidationError, field_validator, model_validator

from ttc_sumo.envs.migrations import migrate_env_options
from ttc_sumo.observations import OBSERVATIONS
from ttc_sumo.registry import Registry
from ttc_sumo.road.scenario import AutonomousVehicles, Scenario
from ttc_sumo.safety import SAFETY_LAYERS, SafetyLayerType

AvDriver = Literal["policy", "sumo"]
ResetMode = Literal["reload", "fast"]


def _registered(registry: Registry, name: str) -> str:
    registry.get(name)  # UnknownName (a ValueError) lists the choices
    return name


class EnvConfig(BaseModel):
    """What defines an episode's dynamics and the AVs' observations.

    Each field's ``description`` is its one-line documentation (and the help of its CLI flag).
    On ``reset``: ``"reload"`` (default, every committed result) reloads SUMO with a seed drawn
    from the episode's seed, so ``reset(seed=s)`` gives the same episode in any process and at
    any point of a run. ``"fast"`` keeps SUMO loaded and replaces the vehicles (~1 ms instead of
    ~6); the start state is the same as with ``"reload"`` for every seed, but SUMO's own random
    streams (the background drivers' dawdling, speed factors) go on from the previous episode.
    The same sequence of seeds and actions then gives the same episodes in any process, and an
    env's first episode equals the reload one; a later episode alone is not reproducible by its
    seed. SUMO has no cheaper way to reseed a loaded simulation (docs/env.md, "Fast reset").
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    obs: str = Field(
        "kinematic",
        description="observation: kinematic (the paper's 16 x 5 baseline), ttc (the 3 x 3 x 10 TTC grid), "
        "ttc_goal (TTC grid + route features), or a registered one",
    )
    av_driver: AvDriver = Field(
        "policy",
        description="policy: the actions drive the AVs, SUMO's safety off; sumo: SUMO's Krauss/LC2013 drive them "
        "with safety on (the rule-based baseline)",
    )
    safety: str = Field(
        "none",
        description="safety layer between the policy and SUMO: none, scs (the paper's), scs-brake, sumo "
        "(SUMO's own safety), shield (fail-safe), or a registered one",
    )
    ttc_threshold: float = Field(3.0, gt=0, description="SCS threshold, s: an AV whose TTC is below it is re-examined")
    ttc_horizon: float = Field(10.0, gt=0, description="TTC look-ahead, s, of the TTC observation and the SCS")
    ttc_bin_width: float = Field(1.0, gt=0, description="TTC bin width, s, of the TTC observation")
    target_speeds: tuple[PositiveFloat, ...] | None = Field(
        None,
        description="the AVs' target speeds (m/s, increasing) that FASTER/SLOWER step between, instead of the "
        "scenario's autonomous.target_speeds; the speed reward keeps the scenario's range",
    )
    reset: ResetMode = Field(
        "reload",
        description="reload: SUMO reloads per episode, every episode reproducible by its seed; fast: SUMO stays "
        "loaded (~5x cheaper resets), reproducible as a whole sequence only (docs/env.md, 'Fast reset')",
    )

    @field_validator("obs")
    @classmethod
    def _known_obs(cls, v: str) -> str:
        return _registered(OBSERVATIONS, v)

    @field_validator("safety")
    @classmethod
    def _known_safety(cls, v: str) -> str:
        return _registered(SAFETY_LAYERS, v)

    @field_validator("target_speeds")
    @classmethod
    def _increasing(cls, v: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if v is not None and (len(v) < 1 or list(v) != sorted(set(v))):
            raise ValueError(f"target_speeds must be strictly increasing, got {list(v)}")
        return v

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

    @classmethod
    def with_options(cls, config: EnvConfig | None = None, **options: Any) -> EnvConfig:
        """``config`` (default: the defaults) with the fields ``options`` on top, validated."""
        if config is not None and not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}; pass options as keywords")
        return cls.model_validate({**(config or cls()).model_dump(), **options})

    @classmethod
    def from_saved(cls, data: dict[str, Any]) -> EnvConfig:
        """An ``EnvConfig`` from a file's options, old spellings included (:mod:`~ttc_sumo.envs.migrations`)."""
        return cls.model_validate(migrate_env_options(data))

    def scenario_for(self, scenario: Scenario) -> Scenario:
        """``scenario`` with these options' :attr:`target_speeds` for the AVs (itself if None)."""
        if self.target_speeds is None:
            return scenario
        try:
            av = AutonomousVehicles.model_validate(
                {**scenario.autonomous.model_dump(), "target_speeds": self.target_speeds}
            )
        except ValidationError as exc:
            msg = "; ".join(e["msg"].removeprefix("Value error, ") for e in exc.errors())
            raise ValueError(f"target_speeds {list(self.target_speeds)}: {msg} (scenario {scenario.name!r})") from None
        return scenario.model_copy(update={"autonomous": av})

    @property
    def layer(self) -> SafetyLayerType:
        """The registry entry of :attr:`safety`."""
        return SAFETY_LAYERS.get(self.safety)

    @property
    def scs(self) -> bool:
        """Whether the paper's safety check system wraps the actions (the ``scs`` field of ``--json``)."""
        return self.safety in ("scs", "scs-brake")

    @property
    def scs_brake(self) -> bool:
        """Whether the SCS may also choose the safety-only BRAKE (the ``scs_brake`` field of ``--json``)."""
        return self.safety == "scs-brake"

    def observation_space(self) -> spaces.Box:
        """The observation space of one AV (no SUMO needed)."""
        return OBSERVATIONS.get(self.obs).space(self)

    def describe_safety(self) -> str:
        """One word for logs and tables: ``scs(threshold=3.0)``, ``scs(threshold=3.0, brake)``,
        ``no-scs``, ``shield``, ``sumo-safety``."""
        return self.layer.label(self)
