"""Where vehicles start: random, non-overlapping positions (driven by the env's RNG) or
given ones, on the net's start edges. Pure: no SUMO calls."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ttc_sumo.road.scenario import Scenario, ScenarioError

if TYPE_CHECKING:
    from ttc_sumo.road.lanes import LaneInfo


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
    # the draws of ``rng.choice(np.flatnonzero(counts < capacity))`` per vehicle, 8x cheaper
    counts = [0] * n_lanes
    free = list(range(n_lanes))
    for _ in range(n):
        lane = free[int(rng.integers(len(free)))]
        counts[lane] += 1
        if counts[lane] >= capacity:
            free.remove(lane)
    return np.array(counts, dtype=int)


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


class StartEdge(NamedTuple):
    """A start edge's lane count and the length vehicles may start on."""

    n_lanes: int
    length: float


class Start(NamedTuple):
    """One vehicle's start: ``kind`` av|env, ``origin`` main|ramp, lane index on the start
    edge, front position (m) and speed (m/s)."""

    kind: str
    origin: str
    lane: int
    pos: float
    speed: float


#: The first SUMO lane of each origin's start edge.
START_LANES = {"main": "upstream_0", "ramp": "onramp_0"}


def start_edges(scenario: Scenario, lanes: Mapping[str, LaneInfo]) -> dict[str, StartEdge]:
    """The start edges of ``scenario`` on a net with lane table ``lanes`` (a generated net's
    edge may be a little shorter than the nominal length; a given net's is taken as is)."""
    g = scenario.network
    nominal = {"main": g.upstream_length, "ramp": g.ramp_length}
    out = {}
    for origin, lane in START_LANES.items():
        info = lanes[lane]
        length = info.length if scenario.net_file is not None else min(info.length, nominal[origin])
        out[origin] = StartEdge(info.n_lanes, length)
    return out


def check_start_capacity(scenario: Scenario, edges: Mapping[str, StartEdge]) -> None:
    """Raise :class:`ScenarioError` if the scenario's vehicles cannot start apart on the net."""
    sp = scenario.spawn
    for origin, edge in edges.items():
        n = getattr(scenario.autonomous, origin) + getattr(scenario.environmental, origin)
        cap = edge.n_lanes * (int(np.floor((edge.length - 2 * sp.margin) / sp.min_spacing)) + 1)
        if n > cap:
            raise ScenarioError(
                f"scenario '{scenario.name}': {n} vehicles start on the {origin} road but its "
                f"start edge fits {cap} (spawn.min_spacing, spawn.margin)"
            )


def random_starts(scenario: Scenario, edges: Mapping[str, StartEdge], rng: np.random.Generator) -> list[Start]:
    """The scenario's random start (see :func:`sample_placements`), at the spawn speeds."""
    sc = scenario
    origins = {
        "main": (sc.autonomous.main, sc.environmental.main),
        "ramp": (sc.autonomous.ramp, sc.environmental.ramp),
    }
    geometry = {o: (e.n_lanes, e.length) for o, e in edges.items()}
    placements = sample_placements(origins, geometry, sc.spawn.margin, sc.spawn.min_spacing, rng)
    speeds = {"main": sc.spawn.main_speed, "ramp": sc.spawn.ramp_speed}
    return [Start(p.kind, p.origin, p.lane, p.pos, speeds[p.origin]) for p in placements]


def custom_starts(items: list[dict[str, Any]], edges: Mapping[str, StartEdge], n_avs: int) -> list[Start]:
    """Validate ``reset(options={"placements": items})``: dicts with kind (av|env), origin
    (main|ramp), lane (index on the start edge), pos (m) and speed (m/s); exactly ``n_avs`` AVs."""
    out = []
    for i, item in enumerate(items):
        extra = set(item) - set(Start._fields)
        if extra:
            raise ValueError(f"placements[{i}]: unknown keys {sorted(extra)}")
        kind, origin = item.get("kind"), item.get("origin", "main")
        if kind not in ("av", "env") or origin not in ("main", "ramp"):
            raise ValueError(f"placements[{i}]: kind must be av|env and origin main|ramp, got {kind!r}, {origin!r}")
        lane = int(item.get("lane", 0))
        if not 0 <= lane < edges[origin].n_lanes:
            raise ValueError(f"placements[{i}]: lane {lane} does not exist on the {origin} start edge")
        pos = float(item["pos"])
        if not 0 <= pos <= edges[origin].length:
            raise ValueError(f"placements[{i}]: pos {pos} is outside the {origin} start edge")
        out.append(Start(kind, origin, lane, pos, float(item.get("speed", 0.0))))
    got = sum(1 for s in out if s.kind == "av")
    if got != n_avs:
        raise ValueError(f"placements: {got} AVs given but the scenario has {n_avs}")
    return out
