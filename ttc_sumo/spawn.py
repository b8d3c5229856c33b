"""Random, non-overlapping start positions (pure; driven by the env's RNG)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Placement:
    """Where one vehicle starts: ``origin`` 'main' or 'ramp', lane index on its start edge."""

    kind: str  # "av" or "env"
    origin: str
    lane: int
    pos: float


def positions_in_lane(n: int, length: float, margin: float, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` sorted front positions, uniform over the configurations at least ``spacing`` apart
    inside ``[margin, length - margin]`` (the "stick-breaking" construction)."""
    if n == 0:
        return np.zeros(0)
    slack = length - 2 * margin - (n - 1) * spacing
    if slack < 0:
        raise ValueError(f"{n} vehicles at {spacing} m spacing do not fit in {length} m")
    return margin + np.sort(rng.uniform(0.0, slack, n)) + spacing * np.arange(n)


def split_lanes(n: int, n_lanes: int, capacity: int, rng: np.random.Generator) -> np.ndarray:
    """How many of ``n`` vehicles go in each lane: uniform at random within ``capacity``."""
    counts = np.zeros(n_lanes, dtype=int)
    for _ in range(n):
        free = np.flatnonzero(counts < capacity)
        counts[rng.choice(free)] += 1
    return counts


def sample_placements(
    origins: dict[str, tuple[int, int]],
    lane_geometry: dict[str, tuple[int, float]],
    margin: float,
    spacing: float,
    rng: np.random.Generator,
) -> list[Placement]:
    """Placements for ``origins[name] = (n_av, n_env)`` on start edges with
    ``lane_geometry[name] = (n_lanes, length)``; AVs and environmental vehicles are
    shuffled among the sampled slots."""
    out: list[Placement] = []
    for origin, (n_av, n_env) in origins.items():
        n_lanes, length = lane_geometry[origin]
        cap = int(np.floor((length - 2 * margin) / spacing)) + 1
        counts = split_lanes(n_av + n_env, n_lanes, cap, rng)
        slots = [
            (lane, p) for lane in range(n_lanes) for p in positions_in_lane(counts[lane], length, margin, spacing, rng)
        ]
        kinds = np.array(["av"] * n_av + ["env"] * n_env)
        rng.shuffle(kinds)
        out += [Placement(str(k), origin, lane, float(p)) for k, (lane, p) in zip(kinds, slots, strict=True)]
    return out
