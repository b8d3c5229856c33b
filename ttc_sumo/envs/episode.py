"""Everything that lives for one episode, in one object: a new :class:`Episode` at every reset,
so that no per-episode state is ever carried over or cleared by hand."""

from __future__ import annotations

from dataclasses import dataclass, field

from ttc_sumo.envs.metrics import EpisodeMetrics
from ttc_sumo.safety.supervision import SupervisionState
from ttc_sumo.state.readings import VehicleParams


@dataclass
class Episode:
    """One episode's state.

    Attributes:
        index: the episode's number in this env (0 for the first reset).
        t0: SUMO's time at its start (s).
        params: every inserted vehicle's parameters; ``default``: those of a vehicle that was
            not (e.g. added through libsumo by a user): the scenario's background vehicle.
        target: each AV's target-speed index (into the scenario's ``target_speeds``).
        obstacles: the static obstacles' ids.
        braking: AVs executing BRAKE (speed 0 commanded, held until another action).
        replaced: AVs whose action the safety layer replaced at the last decision.
        supervision: the supervising layer's marks (and the monitor's findings).
        collided: AVs that were in a SUMO collision this episode (each counts once).
        metrics: what the episode counts.
    """

    index: int = -1
    t0: float = 0.0
    params: dict[str, VehicleParams] = field(default_factory=dict)
    default: VehicleParams = VehicleParams(5.0, 2.6, 4.5, 33.33, False, False)
    target: dict[str, int] = field(default_factory=dict)
    obstacles: tuple[str, ...] = ()
    braking: set[str] = field(default_factory=set)
    replaced: set[str] = field(default_factory=set)
    supervision: SupervisionState = field(default_factory=SupervisionState)
    collided: set[str] = field(default_factory=set)
    metrics: EpisodeMetrics = field(default_factory=EpisodeMetrics)

    def params_of(self, vid: str) -> VehicleParams:
        """The parameters of ``vid`` (:attr:`default` for a vehicle the env did not insert)."""
        return self.params.get(vid, self.default)
