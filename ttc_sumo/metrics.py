"""Per-episode metrics of the AVs (what the CLI prints and ``info["episode"]`` carries)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

METRIC_FIELDS = (
    "arrivals",
    "collisions",
    "missed",
    "timeouts",
    "mean_speed",
    "interventions",
    "steps",
    "sim_time",
)


@dataclass
class EpisodeMetrics:
    """Counts are AVs, not events: a collision of two AVs counts 2.

    * ``arrivals``: AVs that entered the off-ramp.
    * ``collisions``: AVs involved in a collision (collider or victim), barrier hits included
      (``barrier`` counts those alone).
    * ``missed``: AVs that passed the exit in a main lane.
    * ``timeouts``: AVs still driving at the time limit.
    * ``mean_speed``: mean AV speed over AV driving time (m/s), sampled at every decision.
    * ``interventions``: actions replaced by the safety check system.
    * ``steps``: decisions; ``sim_time``: simulated seconds.
    """

    arrivals: int = 0
    collisions: int = 0
    barrier: int = 0
    missed: int = 0
    timeouts: int = 0
    interventions: int = 0
    steps: int = 0
    sim_time: float = 0.0
    speed_sum: float = 0.0
    speed_samples: int = 0

    @property
    def mean_speed(self) -> float:
        return self.speed_sum / self.speed_samples if self.speed_samples else 0.0

    def as_dict(self) -> dict[str, float]:
        d = asdict(self)
        d.pop("speed_sum")
        d.pop("speed_samples")
        d["mean_speed"] = round(self.mean_speed, 4)
        d["sim_time"] = round(self.sim_time, 4)
        return d
