"""The AVs' side of SUMO: inserting an episode's vehicles and executing the AVs' actions.

An AV's command is a target speed (an index into the scenario's ``target_speeds``, stepped by
FASTER/SLOWER) or, under BRAKE, speed 0, held until another action; lane changes are requested
at once (see :mod:`ttc_sumo.state.actions`). Under SUMO's own safety (``sumo_guarded``) SUMO
may hold a change back, so it is asked for during the whole decision period.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from ttc_sumo.envs.episode import Episode
from ttc_sumo.road.lanes import LaneMap
from ttc_sumo.road.scenario import Scenario, ScenarioError
from ttc_sumo.road.spawn import START_LANES, Start, check_start_capacity, custom_starts, random_starts, start_edges
from ttc_sumo.safety.base import StepView
from ttc_sumo.safety.worst_case import lane_change_headway, worst_braking
from ttc_sumo.sim.simulation import SumoSimulation
from ttc_sumo.state.actions import BRAKE, LANE_DELTA, closest_target_index, next_target_index
from ttc_sumo.state.readings import VehicleParams, VehicleReadings

#: The start edge of each origin (the edge of :data:`~ttc_sumo.road.spawn.START_LANES`).
START_EDGES = {origin: lane.rsplit("_", 1)[0] for origin, lane in START_LANES.items()}


def _obstacle(length: float) -> VehicleParams:
    return VehicleParams(length, 1.0, 1.0, 0.0, False, True, 0.0, False, 0.0)


class FailSafeStarts(Protocol):
    """A fail-safe layer (``SafetyLayerType.failsafe``): its margin and its induction base."""

    margin: float

    def start_speeds(self, view: StepView) -> np.ndarray: ...


def av_params(scenario: Scenario, bounded: bool = False) -> VehicleParams:
    """The AVs' parameters (one vType for every AV); ``bounded``: the env keeps their braking
    within ``decel`` (:mod:`ttc_sumo.safety.worst_case`)."""
    av = scenario.autonomous.vehicle
    worst = worst_braking(av.decel, av.emergency_decel, bounded)
    return VehicleParams(av.length, av.accel, av.decel, av.max_speed, True, False, av.min_gap, False, worst)


def env_params(scenario: Scenario) -> VehicleParams:
    """The background vehicles' parameters."""
    e, idm = scenario.environmental.vehicle, scenario.environmental.model == "idm"
    worst = worst_braking(e.decel, e.emergency_decel, False)
    return VehicleParams(e.length, e.accel, e.decel, e.max_speed, False, False, e.min_gap, idm, worst)


def _check_spacing(scenario: Scenario, margin: float) -> None:
    """Refuse a spawn whose closest starts leave no fail-safe even standing."""
    sp, longest = scenario.spawn, max(scenario.autonomous.vehicle.length, scenario.environmental.vehicle.length)
    if sp.min_spacing - longest <= margin:
        raise ScenarioError(
            f"scenario '{scenario.name}': spawn.min_spacing {sp.min_spacing} m leaves "
            f"{sp.min_spacing - longest:.2f} m between bumpers; the shield's fail-safe needs more than {margin} m"
        )


class Actuation:
    """Executes the AVs' actions in ``sim`` (see the module docstring).

    Args:
        sim: the SUMO adapter.
        lane_map: the net's lanes in the road frame.
        scenario: the scenario (target speeds, decision period, obstacles).
        policy_driven: the actions drive the AVs (``av_driver="policy"``); else SUMO does.
        sumo_guarded: the AVs drive under SUMO's own safety (``--safety sumo``).
    """

    def __init__(
        self,
        sim: SumoSimulation,
        lane_map: LaneMap,
        scenario: Scenario,
        policy_driven: bool,
        sumo_guarded: bool,
        failsafe: FailSafeStarts | None = None,
    ) -> None:
        self.sim = sim
        self.lane_map = lane_map
        self.scenario = scenario
        self.target_speeds = np.asarray(scenario.autonomous.target_speeds, dtype=float)
        self.policy_driven = policy_driven
        self.sumo_guarded = sumo_guarded
        self.failsafe = failsafe
        self.start_edges = start_edges(scenario, lane_map.lanes)
        check_start_capacity(scenario, self.start_edges)
        self.av = av_params(scenario, bounded=failsafe is not None)
        self.tau = None if failsafe is None else self._headway(failsafe.margin)
        if failsafe is not None:
            _check_spacing(scenario, failsafe.margin)

    def _headway(self, margin: float) -> float:
        av, env, e = self.scenario.autonomous.vehicle, env_params(self.scenario), self.scenario.environmental.vehicle
        top = min(float(self.target_speeds.max()), av.max_speed)
        return lane_change_headway(
            top, av.decel, av.min_gap, (e.max_speed, e.decel, env.worst_decel), self.sim.step_length, margin
        )

    def insert(self, starts: list[Start], avs: list[str], index: int) -> Episode:
        """Add the vehicles and obstacles, insert them with one SUMO step, take the AVs over;
        the new episode (number ``index``)."""
        sc, sim = self.scenario, self.sim
        ep = Episode(index=index, default=env_params(sc))
        for st in starts:
            self._add(ep, st)
        for k, ob in enumerate(sc.obstacles):
            vid = f"obstacle_{k}"
            sim.add_vehicle(vid, "obstacle", f"obstacle_{k}", ob.lane, ob.position, 0.0)
            ep.params[vid] = _obstacle(ob.length)
        ep.obstacles = tuple(f"obstacle_{k}" for k in range(len(sc.obstacles)))
        sim.step()  # inserts everything (insertion checks are off)
        missing = set(ep.params) - set(sim.vehicle_ids())
        if missing:
            raise RuntimeError(f"SUMO did not insert {sorted(missing)}; check the spawn settings")
        for vid in ep.obstacles:
            sim.hold(vid)
        if self.policy_driven:
            for vid in avs:
                if self.sumo_guarded:
                    sim.set_guarded(vid)
                else:
                    sim.set_manual(vid)
                sim.set_speed(vid, float(self.target_speeds[ep.target[vid]]))
                if self.tau is not None:  # the worst-case model's enforced premises (safety.worst_case)
                    sim.bound_braking(vid, self.av.decel)
                    sim.set_tau(vid, self.tau)
        ep.t0 = sim.time
        return ep

    def starts(self, rng: np.random.Generator, placements: list[dict[str, Any]] | None) -> list[Start]:
        """An episode's start: the scenario's random one (or the given ``placements``), each AV's
        speed lowered where the fail-safe layer needs it (:meth:`settle_starts`)."""
        sc = self.scenario
        starts = random_starts(sc, self.start_edges, rng)
        if placements is not None:
            starts = custom_starts(placements, self.start_edges, sc.n_avs)
        return self.settle_starts(starts) if self.failsafe is not None else starts

    def settle_starts(self, starts: list[Start]) -> list[Start]:
        """The starts with speeds lowered where the fail-safe layer needs it (its ``start_speeds``,
        the induction base): every AV, and every background vehicle too (so that none starts where
        it cannot keep from running into the AV ahead: SUMO would crash it into a slowed AV)."""
        assert self.failsafe is not None
        settled = self.failsafe.start_speeds(self._start_view(starts))
        if (settled[: len(starts)] < 0).any():
            raise ScenarioError(
                f"scenario '{self.scenario.name}': a vehicle starts with no fail-safe even standing "
                "(spawn.min_spacing too small for the vehicles' length and the shield's margin)"
            )
        # down to the mm/s SUMO takes (sim.add_vehicle), never up
        return [
            st._replace(speed=min(st.speed, math.floor(float(v) * 1000) / 1000))
            for st, v in zip(starts, settled[: len(starts)], strict=True)
        ]

    def _start_view(self, starts: list[Start]) -> StepView:
        """The starts, then the static obstacles, in the road frame; every start an ego of the
        view (braking at its decel, behind its leader braking at its worst)."""
        sc, lm, env = self.scenario, self.lane_map, env_params(self.scenario)
        rows = [
            (f"{START_EDGES[st.origin]}_{st.lane}", st.pos, st.speed, self.av if st.kind == "av" else env)
            for st in starts
        ]
        rows += [(f"main_{ob.lane}", ob.position, 0.0, _obstacle(ob.length)) for ob in sc.obstacles]
        s, road_lane = lm.locate([r[0] for r in rows], np.array([r[1] for r in rows], dtype=float))
        speed = np.array([r[2] for r in rows], dtype=float)
        cols = np.array(
            [(p.length, p.worst_decel, p.is_static, p.accel, p.decel, p.min_gap) for *_, p in rows], dtype=float
        ).reshape(-1, 6)
        static, ego = cols[:, 2].astype(bool), np.arange(len(starts))
        return StepView(
            s, road_lane, speed, cols[:, 0], cols[:, 1], static, ~static, ego, cols[ego, 3], cols[ego, 4], speed[ego],
            float(lm.road.barriers[0]), cols[ego, 5], np.ascontiguousarray(cols[:, 3]),
        )  # fmt: skip

    def _add(self, ep: Episode, st: Start) -> None:
        """Add one start's vehicle (ids in order of kind: av_0, av_1, ..., env_0, ...)."""
        kind = "av" if st.kind == "av" else "env"
        vid = f"{kind}_{sum(1 for v in ep.params if v.startswith(kind + '_'))}"
        self.sim.add_vehicle(vid, f"{kind}_{st.origin}", kind, st.lane, st.pos, st.speed)
        ep.params[vid] = self.av if kind == "av" else ep.default
        if kind == "av":
            ep.target[vid] = closest_target_index(st.speed, self.target_speeds)

    def command(self, ep: Episode, agent: str) -> float:
        """The speed the AV's executed action commands (0 while it brakes)."""
        return 0.0 if agent in ep.braking else float(self.target_speeds[ep.target[agent]])

    def apply(
        self, ep: Episode, agents: list[str], executed: dict[str, int], readings: VehicleReadings
    ) -> tuple[dict[str, bool], dict[str, int]]:
        """Send the executed actions to SUMO; per AV whether it asked for a lane change, and
        the SUMO lane index of those that did."""
        lane_changed = dict.fromkeys(agents, False)
        planned_lane: dict[str, int] = {}
        if not self.policy_driven:
            return lane_changed, planned_lane
        capped = ep.supervision.capped
        for a in agents:
            if a in capped and executed[a] != BRAKE:  # lift the last period's braking
                self.sim.set_speed(a, float(self.target_speeds[ep.target[a]]))
            target = self._apply(ep, a, executed[a], readings)
            if target is not None:
                planned_lane[a] = target
                lane_changed[a] = True
        return lane_changed, planned_lane

    def _apply(self, ep: Episode, vid: str, action: int, readings: VehicleReadings) -> int | None:
        """Send ``action`` to SUMO; the target lane index if it changes lanes."""
        if action == BRAKE:
            self.sim.set_speed(vid, 0.0)  # at most decel (speed mode 6), held until released
            ep.braking.add(vid)
            return None
        target_lane = self._change_lane(vid, int(LANE_DELTA[action]), readings)
        new = next_target_index(ep.target[vid], action, len(self.target_speeds))
        if new != ep.target[vid] or vid in ep.braking:
            ep.braking.discard(vid)
            ep.target[vid] = new
            self.sim.set_speed(vid, float(self.target_speeds[new]))
        return target_lane

    def _change_lane(self, vid: str, delta: int, readings: VehicleReadings) -> int | None:
        lane_id = readings.lane_of(vid)
        if not delta or lane_id is None:
            return None
        info = self.lane_map.lanes[lane_id]
        target = info.index + delta
        if not 0 <= target < info.n_lanes:
            return None
        # SUMO's safety may hold the change back: keep asking for the whole decision
        hold = self.scenario.decision_period - self.sim.step_length if self.sumo_guarded else None
        self.sim.change_lane(vid, target, hold)
        return target
