"""A supervising layer's work between decisions, and the monitor of its invariant.

At every SUMO step of a decision period, :class:`StepSupervision` reads every vehicle once (one
libsumo call: :meth:`~ttc_sumo.sim.simulation.SumoSimulation.read_watched`) into the road frame,
hands the layer a :class:`~ttc_sumo.safety.base.StepView`, brakes the AVs whose next step would
break its invariant and releases the ones that no longer need it.

**The monitor** checks, at the same moment and on the same reading, the invariant the layer's
proof uses: every driving AV's fail-safe gap (:attr:`~ttc_sumo.safety.base.SupervisorStep.gap`)
stays above the layer's ``margin``. A violation is a bug to be found, like a crash: each one
(an AV whose gap falls below the margin after it was above it) is counted and recorded with
its moment and cause, judged from the reading before:

* ``cut_in`` -- its leader changed while it kept its lane (a vehicle moved in front of it);
* ``own_lane_change`` -- it changed lanes itself (the layer admitted the change);
* ``leader_braking`` -- its leader braked harder than the worst-case model allows;
* ``start`` -- the first step of the episode (the induction base failed);
* ``model`` -- none of these: the invariant broke by itself (a bug in the math or actuation).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ttc_sumo.road.lanes import LaneMap
from ttc_sumo.safety.base import StepView, Supervisor
from ttc_sumo.sim.simulation import SumoSimulation
from ttc_sumo.state.readings import VehicleParams, VehicleReadings

#: Slack (m) of the monitor against floating-point noise.
MONITOR_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Violation:
    """One AV whose fail-safe gap fell below the margin."""

    time: float
    av: str
    gap: float
    leader: str
    cause: str

    def as_dict(self) -> dict[str, float | str]:
        return {"time": self.time, "av": self.av, "gap": round(self.gap, 4), "leader": self.leader, "cause": self.cause}


@dataclass
class SupervisionState:
    """The supervision's marks of an episode.

    Attributes:
        capped: AVs it is braking below their command now.
        braked: SUMO steps of this decision period in which it braked each AV.
        violations: every violation of the episode, in order.
        violated: AVs whose gap is below the margin now.
        last: per AV at the last step: its road lane, its leader's id and that leader's speed.
        min_gap: the smallest fail-safe gap of each AV in this decision period.
        period_violations: each AV's violations in this decision period.
        held: the vehicles whose lane changes are switched off now.
    """

    capped: set[str] = field(default_factory=set)
    braked: dict[str, int] = field(default_factory=dict)
    violations: list[Violation] = field(default_factory=list)
    violated: set[str] = field(default_factory=set)
    last: dict[str, tuple[int, str, float]] = field(default_factory=dict)
    min_gap: dict[str, float] = field(default_factory=dict)
    period_violations: dict[str, int] = field(default_factory=dict)
    held: set[str] = field(default_factory=set)

    def new_period(self) -> None:
        """A new decision period: its braking marks, gaps and counts start empty (the episode's
        violations stay)."""
        self.capped = set()
        self.braked = {}
        self.min_gap = {}
        self.period_violations = {}


class StepSupervision:
    """Runs ``layer.supervise`` and the monitor at every SUMO step (see the module docstring).

    Args:
        layer: the supervising safety layer.
        sim: the SUMO adapter.
        lane_map: the net's lanes in the road frame.
    """

    def __init__(self, layer: Supervisor, sim: SumoSimulation, lane_map: LaneMap) -> None:
        self.layer = layer
        self.sim = sim
        self.lane_map = lane_map
        self.barrier = float(lane_map.road.barriers[0]) if len(lane_map.road.barriers) else -np.inf
        self._columns: tuple[tuple[str, ...] | None, np.ndarray] = (None, np.zeros((0, 6)))

    def start(self, readings: VehicleReadings) -> None:
        """A new episode: read these vehicles at every step from now on."""
        self.sim.watch(readings.ids)

    def step(
        self,
        state: SupervisionState,
        agents: list[str],
        command: Callable[[str], float],
        params_of: Callable[[str], VehicleParams],
        time: float,
    ) -> list[str]:
        """One SUMO step for the driving ``agents`` (``command``: the speed each one's executed
        action commands; ``time``: seconds into the episode); returns the AVs it started to
        brake now."""
        ids, lanes, pos, speed = self.sim.read_watched()
        row = {vid: k for k, vid in enumerate(ids)}
        live = [a for a in agents if a in row]
        if not live:
            return []
        s, lane = self.lane_map.locate(lanes, pos)
        cols = self._params(ids, params_of)
        ego = np.array([row[a] for a in live], dtype=np.int64)
        accel, decel = cols[ego, 1], cols[ego, 2]
        commanded = np.array([command(a) for a in live])
        v = speed[ego]
        desired = np.minimum(
            np.maximum(commanded, np.maximum(v - decel * self.sim.step_length, 0.0)), v + accel * self.sim.step_length
        )
        static = cols[:, 4].astype(bool)
        changer = ~static
        changer[ego] = False  # the policy's AVs change lanes only at decisions, checked there
        view = StepView(
            s, lane, speed, cols[:, 0], cols[:, 3], static, changer, ego, accel, decel, desired, self.barrier
        )
        out = self.layer.supervise(view)
        self._monitor(state, live, ids, view, out.gap, out.leader, time)
        self._hold_lanes(state, ids, out.block)
        return self._apply(state, live, out.speeds, desired, commanded)

    def _hold_lanes(self, state: SupervisionState, ids: tuple[str, ...], block: np.ndarray) -> None:
        """Switch SUMO's lane changes off for the vehicles whose change would break an AV's
        invariant (the premise :mod:`ttc_sumo.safety.worst_case` enforces), on again after."""
        now = {ids[j] for j in np.flatnonzero(block)}
        for vid in now - state.held:
            self.sim.hold_lane(vid, True)
        for vid in state.held - now:
            if vid in ids:
                self.sim.hold_lane(vid, False)
        state.held = now

    def _params(self, ids: tuple[str, ...], params_of: Callable[[str], VehicleParams]) -> np.ndarray:
        """Columns length, accel, decel, worst decel, static of ``ids`` (rebuilt when they change)."""
        if self._columns[0] != ids:
            ps = [params_of(v) for v in ids]
            cols = np.array([(p.length, p.accel, p.decel, p.worst_decel, p.is_static, 0.0) for p in ps], dtype=float)
            self._columns = (ids, cols.reshape(len(ids), 6))
        return self._columns[1]

    def _monitor(
        self,
        state: SupervisionState,
        live: list[str],
        ids: tuple[str, ...],
        view: StepView,
        gap: np.ndarray,
        leader: np.ndarray,
        time: float,
    ) -> None:
        margin = self.layer.margin - MONITOR_TOLERANCE
        dt = self.sim.step_length
        for k, a in enumerate(live):
            j = int(leader[k])
            lead_id = ids[j] if j >= 0 else ""
            lead_speed = float(view.speed[j]) if j >= 0 else 0.0
            g = float(gap[k])
            state.min_gap[a] = min(state.min_gap.get(a, np.inf), g)
            lane = int(view.lane[view.ego[k]])
            before = state.last.get(a)
            if g < margin and a not in state.violated:
                state.violated.add(a)
                worst = float(view.worst_decel[j]) if j >= 0 else 0.0
                state.violations.append(
                    Violation(round(time, 3), a, g, lead_id, _cause(before, lane, lead_id, lead_speed, worst, dt))
                )
            elif g >= margin:
                state.violated.discard(a)
            state.last[a] = (lane, lead_id, lead_speed)

    def _apply(
        self, state: SupervisionState, agents: list[str], safe: np.ndarray, desired: np.ndarray, commanded: np.ndarray
    ) -> list[str]:
        started = []
        for k, a in enumerate(agents):
            if safe[k] < desired[k] - 1e-9:
                self.sim.set_speed(a, float(safe[k]))
                if a not in state.capped:
                    started.append(a)
                state.capped.add(a)
                state.braked[a] = state.braked.get(a, 0) + 1
            elif a in state.capped:
                self.sim.set_speed(a, float(commanded[k]))
                state.capped.discard(a)
        return started


def _cause(
    before: tuple[int, str, float] | None, lane: int, leader: str, lead_speed: float, worst: float, dt: float
) -> str:
    """Why an AV's fail-safe broke at this step (see the module docstring)."""
    if before is None:
        return "start"
    lane0, leader0, speed0 = before
    if lane != lane0:
        return "own_lane_change"
    if leader != leader0:
        return "cut_in"
    if leader and (speed0 - lead_speed) / dt > worst + 1e-6:
        return "leader_braking"
    return "model"
