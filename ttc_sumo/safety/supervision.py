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

from ttc_sumo.kernels.failsafe import next_speeds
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
        commands: each AV's commanded speed in this decision period (what its action asks).
        capped: AVs it is braking below their command now.
        braked: SUMO steps of this decision period in which it braked each AV.
        violations: every violation of the episode, in order.
        violated: AVs whose gap is below the margin now.
        period_violations: each AV's violations in this decision period.
        held: the vehicles whose lane changes are switched off now.
        last: the previous step's AVs, ids, leader rows, AV lanes and speeds (for the causes).
    """

    commands: dict[str, float] = field(default_factory=dict)
    capped: set[str] = field(default_factory=set)
    braked: dict[str, int] = field(default_factory=dict)
    violations: list[Violation] = field(default_factory=list)
    violated: set[str] = field(default_factory=set)
    period_violations: dict[str, int] = field(default_factory=dict)
    held: set[str] = field(default_factory=set)
    last: tuple | None = None

    def new_period(self, commands: dict[str, float]) -> None:
        """A new decision period with these commands: its braking marks and counts start empty
        (the episode's violations stay)."""
        self.commands = commands
        self.capped = set()
        self.braked = {}
        self.period_violations = {}


@dataclass(frozen=True)
class _Frame:
    """What stays the same while neither the vehicles nor the driving AVs change (contiguous
    columns: the compiled kernels take them as they are)."""

    live: list[str]
    ego: np.ndarray
    length: np.ndarray
    worst: np.ndarray
    static: np.ndarray
    changer: np.ndarray
    accel: np.ndarray  # of the AVs
    decel: np.ndarray
    min_gap: np.ndarray
    vehicle_accel: np.ndarray  # of every vehicle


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
        self._frame: tuple[tuple, _Frame] | None = None
        self._rows: tuple[list[str], np.ndarray] = ([], np.zeros(0, dtype=np.intp))

    @classmethod
    def of(cls, layer: object, sim: SumoSimulation, lane_map: LaneMap) -> StepSupervision | None:
        """The supervision of ``layer`` if it supervises between decisions (a :class:`Supervisor`), else None."""
        return cls(layer, sim, lane_map) if isinstance(layer, Supervisor) else None

    def start(self, readings: VehicleReadings) -> None:
        """A new episode: read these vehicles at every step from now on."""
        self.sim.watch(readings.ids)
        self._frame = None

    def step(
        self, state: SupervisionState, agents: list[str], params_of: Callable[[str], VehicleParams], time: float
    ) -> list[str]:
        """One SUMO step for the driving ``agents`` (``time``: seconds into the episode); returns
        the AVs it started to brake now."""
        ids, lanes, pos, speed = self.sim.read_watched()
        fr = self._frame_of(ids, agents, params_of)
        if not fr.live:
            return []
        if self._rows[0] != lanes:  # the lanes change far less often than the positions
            self._rows = (lanes, self.lane_map.rows(lanes))
        s, lane = self.lane_map.at(self._rows[1], pos)
        commanded = np.array([state.commands[a] for a in fr.live])
        desired = next_speeds(speed[fr.ego], commanded, fr.accel, fr.decel, self.sim.step_length)
        view = StepView(
            s,
            lane,
            speed,
            fr.length,
            fr.worst,
            fr.static,
            fr.changer,
            fr.ego,
            fr.accel,
            fr.decel,
            desired,
            self.barrier,
            fr.min_gap,
            fr.vehicle_accel,
        )
        out = self.layer.supervise(view)
        if state.violated or out.gap.min() < self.layer.margin - MONITOR_TOLERANCE:
            self._monitor(state, fr.live, ids, view, out.gap, out.leader, time)
        state.last = (fr.live, ids, out.leader, lane, speed, fr.ego)
        if state.held or out.block.any():
            self._hold_lanes(state, ids, out.block)
        if state.capped or (out.speeds < desired - 1e-9).any():
            return self._apply(state, fr.live, out.speeds, desired, commanded)
        return []

    def _frame_of(self, ids: tuple[str, ...], agents: list[str], params_of: Callable[[str], VehicleParams]) -> _Frame:
        key = (ids, tuple(agents))
        if self._frame is None or self._frame[0] != key:
            row = {vid: k for k, vid in enumerate(ids)}
            live = [a for a in agents if a in row]
            ps = [params_of(v) for v in ids]
            ego = np.array([row[a] for a in live], dtype=np.int64)
            static = np.array([p.is_static for p in ps], dtype=bool)
            changer = ~static
            changer[ego] = False  # the policy's AVs change lanes only at decisions, checked there
            col = lambda f: np.ascontiguousarray([getattr(p, f) for p in ps], dtype=float)  # noqa: E731
            accel, decel = col("accel"), col("decel")
            frame = _Frame(
                live, ego, col("length"), col("worst_decel"), static, changer, accel[ego], decel[ego],
                col("min_gap")[ego], accel,
            )  # fmt: skip
            self._frame = (key, frame)
        return self._frame[1]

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
        """Count the AVs whose gap fell below the margin now, with their causes."""
        margin = self.layer.margin - MONITOR_TOLERANCE
        for k, a in enumerate(live):
            if gap[k] >= margin:
                state.violated.discard(a)
                continue
            if a in state.violated:
                continue
            state.violated.add(a)
            j = int(leader[k])
            lead_id = ids[j] if j >= 0 else ""
            lead = (lead_id, float(view.speed[j]) if j >= 0 else 0.0, float(view.worst_decel[j]) if j >= 0 else 0.0)
            cause = _cause(_before(state.last, a), int(view.lane[view.ego[k]]), lead, self.sim.step_length)
            state.violations.append(Violation(round(time, 3), a, float(gap[k]), lead_id, cause))
            state.period_violations[a] = state.period_violations.get(a, 0) + 1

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


def _before(last: tuple | None, av: str) -> tuple[int, str, float] | None:
    """``av``'s lane, leader and leader speed at the previous step (None: it was not supervised)."""
    if last is None or av not in last[0]:
        return None
    live, ids, leader, lanes, speed, ego = last
    k = live.index(av)
    j = int(leader[k])
    return int(lanes[ego[k]]), (ids[j] if j >= 0 else ""), (float(speed[j]) if j >= 0 else 0.0)


def _cause(before: tuple[int, str, float] | None, lane: int, lead: tuple[str, float, float], dt: float) -> str:
    """Why an AV's fail-safe broke at this step (see the module docstring); ``lead``: its leader's
    id, speed and worst braking now."""
    if before is None:
        return "start"
    lane0, leader0, speed0 = before
    leader, lead_speed, worst = lead
    if lane != lane0:
        return "own_lane_change"
    if leader != leader0:
        return "cut_in"
    if leader and (speed0 - lead_speed) / dt > worst + 1e-6:
        return "leader_braking"
    return "model"
