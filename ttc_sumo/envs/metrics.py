"""Per-episode metrics of the AVs (what the CLI prints and ``info["episode_metrics"]`` carries).

The metric lists every report uses are derived from :class:`EpisodeMetrics` itself: a
field's ``metadata["reports"]`` names the reports it appears in, so a new metric is one
field here.

* :data:`METRIC_FIELDS` -- per-episode metrics: the CLI table, ``--json`` means.
* :data:`EVAL_FIELDS` -- the columns of training evaluations (``metrics.csv``) and
  ``train_episodes.csv``.
* :data:`FINAL_FIELDS` -- the columns of the experiments' final tables (mean ± std).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

EPISODE, EVAL, FINAL = "episode", "eval", "final"
#: The info key of the last step of an episode that carries its metrics (``as_dict()``).
EPISODE_METRICS = "episode_metrics"


def _metric(default: float, *reports: str, doc: str):
    return field(default=default, metadata={"reports": (EPISODE, *reports), "doc": doc})


@dataclass
class EpisodeMetrics:
    """Counts are AVs, not events: a collision of two AVs counts 2."""

    arrivals: int = _metric(0, EVAL, FINAL, doc="AVs that entered the off-ramp")
    collisions: int = _metric(
        0,
        EVAL,
        FINAL,
        doc="AVs involved in a collision (collider or victim; also one that had arrived or missed the exit), "
        "barrier hits included",
    )
    barrier: int = _metric(0, doc="of the collisions, AVs that hit the end of the acceleration lane")
    missed: int = _metric(0, EVAL, FINAL, doc="AVs that passed the exit in a main lane")
    timeouts: int = _metric(0, EVAL, doc="AVs still driving at the time limit")
    mean_speed: float = _metric(
        0.0, EVAL, FINAL, doc="mean AV speed over AV driving time (m/s), sampled every decision"
    )
    interventions: int = _metric(0, EVAL, FINAL, doc="actions replaced by the safety layer at a decision")
    fallbacks: int = _metric(0, EVAL, FINAL, doc="of those, decisions with no admissible action: the fail-safe ran")
    brakings: int = _metric(0, EVAL, FINAL, doc="AV decisions in which the safety layer braked between decisions")
    invariant_violations: int = _metric(
        0, EVAL, FINAL, doc="times an AV's fail-safe gap fell below the layer's margin (monitored under the shield)"
    )
    steps: int = _metric(0, EVAL, doc="decisions")
    sim_time: float = _metric(0.0, doc="simulated seconds")
    speed_sum: float = field(default=0.0, repr=False)
    speed_samples: int = field(default=0, repr=False)

    def add_speed(self, speed: float) -> None:
        """Sample one AV's speed at a decision."""
        self.speed_sum += speed
        self.speed_samples += 1
        self.mean_speed = self.speed_sum / self.speed_samples

    def count_outcome(self, result: str | None, truncated: bool) -> None:
        """Count one AV's outcome at a decision (``None``: it drives on; timed out if ``truncated``)."""
        if result == "crashed":
            self.collisions += 1
        elif result == "arrived":
            self.arrivals += 1
        elif result == "missed":
            self.missed += 1
        elif truncated:
            self.timeouts += 1

    def as_dict(self) -> dict[str, float]:
        d = asdict(self)
        del d["speed_sum"], d["speed_samples"]
        d["mean_speed"] = round(self.mean_speed, 4)
        d["sim_time"] = round(self.sim_time, 4)
        return d


def _reported_in(report: str) -> tuple[str, ...]:
    return tuple(f.name for f in fields(EpisodeMetrics) if report in f.metadata.get("reports", ()))


METRIC_FIELDS = _reported_in(EPISODE)
EVAL_FIELDS = _reported_in(EVAL)
FINAL_FIELDS = _reported_in(FINAL)
