"""A supervising layer's work between decisions (:class:`~ttc_sumo.safety.base.Supervisor`).

At every SUMO step of a decision period, :class:`StepSupervision` reads what each driving AV
has ahead (SUMO's leader along its route, and the end of the acceleration lane for the AVs
that may drive toward it), asks the layer for the next speeds, brakes the AVs whose next step
would break its invariant and releases the ones that no longer need it. Its marks of the period
live in a :class:`SupervisionState` of the episode.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ttc_sumo.road.lanes import LaneMap
from ttc_sumo.safety.base import Following, Supervisor
from ttc_sumo.sim.simulation import SumoSimulation
from ttc_sumo.state.readings import VehicleParams, VehicleReadings

LEADER_LOOKAHEAD = 250.0  # m: how far along its route an AV's leader is looked for between decisions


@dataclass
class SupervisionState:
    """What the supervision marked in the current decision period.

    Attributes:
        capped: AVs it is braking below their command now.
        braked: SUMO steps of this period in which it braked each AV.
        barrier_watch: AVs that may drive toward the end of the acceleration lane this period.
    """

    capped: set[str] = field(default_factory=set)
    braked: dict[str, int] = field(default_factory=dict)
    barrier_watch: set[str] = field(default_factory=set)


class StepSupervision:
    """Runs ``layer.supervise`` at every SUMO step (see the module docstring).

    Args:
        layer: the supervising safety layer.
        sim: the SUMO adapter.
        lane_map: the net's lanes in the road frame.
        av: the AVs' parameters (every AV has the scenario's AV vType).
    """

    def __init__(self, layer: Supervisor, sim: SumoSimulation, lane_map: LaneMap, av: VehicleParams) -> None:
        self.layer = layer
        self.sim = sim
        self.lane_map = lane_map
        self.av = av

    def begin(self, agents: Iterable[str], readings: VehicleReadings, planned: Mapping[str, int]) -> SupervisionState:
        """A new period: fresh marks, and the AVs to watch near the barrier (those in lane 0
        before it, or changing into the acceleration lane's lane 0, ``planned``: SUMO lane index)."""
        barrier = float(self.lane_map.road.barriers[0])
        watch = set()
        for a in agents:
            i = readings.index.get(a)
            if i is None or readings.s[i] > barrier:
                continue
            info = self.lane_map.lanes[readings.lanes[i]]
            if readings.road_lane[i] == 0 or (info.edge == "accel" and planned.get(a) == 0):
                watch.add(a)
        return SupervisionState(barrier_watch=watch)

    def step(
        self,
        state: SupervisionState,
        agents: list[str],
        command: Callable[[str], float],
        params_of: Callable[[str], VehicleParams],
    ) -> list[str]:
        """One SUMO step for the driving ``agents`` (``command``: the speed each one's executed
        action commands); returns the AVs it started to brake now."""
        if not agents:
            return []
        sim, dt, p = self.sim, self.sim.step_length, self.av
        speed, leaders, gap, lead_speed = sim.following(agents, LEADER_LOOKAHEAD)
        lead = [params_of(vid) if vid else p for vid in leaders]
        lead_static = np.array([q.is_static for q in lead], dtype=bool)
        commanded = np.array([command(a) for a in agents])
        desired = np.minimum(np.maximum(commanded, np.maximum(speed - p.decel * dt, 0.0)), speed + p.accel * dt)
        ones = np.ones(len(agents))
        safe = self.layer.supervise(
            Following(
                gap + p.min_gap,
                speed,
                ones * p.accel,
                ones * p.decel,
                desired,
                np.where(lead_static, 0.0, lead_speed),
                np.array([q.decel for q in lead]),
                lead_static,
                self._barrier_gaps(state, agents),
            )
        )
        return self._apply(state, agents, safe, desired, commanded)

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

    def _barrier_gaps(self, state: SupervisionState, agents: list[str]) -> np.ndarray:
        """Distance from each AV's front to the end of the acceleration lane if it is on the
        ramp or in that lane (read for the watched AVs only), else inf."""
        gaps = np.full(len(agents), np.inf)
        if state.barrier_watch:
            end = float(self.lane_map.road.barriers[0])
            for k, a in enumerate(agents):
                if a in state.barrier_watch:
                    lane, pos = self.sim.lane_position(a)
                    info = self.lane_map.lanes[lane]
                    if info.road_lane == 0 and info.edge in ("onramp", "accel"):
                        gaps[k] = end - (info.offset + pos)
        return gaps
