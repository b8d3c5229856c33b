"""The AVs' side of SUMO: inserting an episode's vehicles and executing the AVs' actions.

An AV's command is a target speed (an index into the scenario's ``target_speeds``, stepped by
FASTER/SLOWER) or, under BRAKE, speed 0, held until another action; lane changes are requested
at once (see :mod:`ttc_sumo.state.actions`). Under SUMO's own safety (``sumo_guarded``) SUMO
may hold a change back, so it is asked for during the whole decision period.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from ttc_sumo.envs.episode import Episode
from ttc_sumo.road.lanes import LaneMap
from ttc_sumo.road.scenario import Scenario, ScenarioError
from ttc_sumo.road.spawn import START_LANES, Start
from ttc_sumo.safety.base import StepView
from ttc_sumo.safety.worst_case import lane_change_headway, worst_braking
from ttc_sumo.sim.simulation import SumoSimulation
from ttc_sumo.state.actions import BRAKE, LANE_DELTA, closest_target_index, next_target_index
from ttc_sumo.state.readings import VehicleParams, VehicleReadings

#: The start edge of each origin (the edge of :data:`~ttc_sumo.road.spawn.START_LANES`).
START_EDGES = {origin: lane.rsplit("_", 1)[0] for origin, lane in START_LANES.items()}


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
        self.av = av_params(scenario, bounded=failsafe is not None)
        self.tau = None if failsafe is None else self._headway(failsafe.margin)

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
        n_av = n_env = 0
        for kind, origin, lane, pos, speed in starts:
            if kind == "av":
                vid = f"av_{n_av}"
                n_av += 1
                sim.add_vehicle(vid, f"av_{origin}", "av", lane, pos, speed)
                ep.params[vid] = self.av
                ep.target[vid] = closest_target_index(speed, self.target_speeds)
            else:
                vid = f"env_{n_env}"
                n_env += 1
                sim.add_vehicle(vid, f"env_{origin}", "env", lane, pos, speed)
                ep.params[vid] = ep.default
        for k, ob in enumerate(sc.obstacles):
            vid = f"obstacle_{k}"
            sim.add_vehicle(vid, "obstacle", f"obstacle_{k}", ob.lane, ob.position, 0.0)
            ep.params[vid] = VehicleParams(ob.length, 1.0, 1.0, 0.0, False, True, 0.0, False, 0.0)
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

    def settle_starts(self, starts: list[Start], obstacles: list[tuple[int, float, float]]) -> list[Start]:
        """The starts with each AV's speed lowered where the fail-safe layer needs it (its
        ``start_speeds``, the induction base); unchanged without one. ``obstacles``: (main lane
        index, position, length) of the static obstacles."""
        if self.failsafe is None:
            return starts
        sc, lm = self.scenario, self.lane_map
        lanes = [f"{START_EDGES[st.origin]}_{st.lane}" for st in starts] + [f"main_{lane}" for lane, _, _ in obstacles]
        pos = np.array([st.pos for st in starts] + [p for _, p, _ in obstacles], dtype=float)
        s, road_lane = lm.locate(lanes, pos)
        params = [self.av if st.kind == "av" else env_params(sc) for st in starts]
        n = len(starts)
        length = np.array([p.length for p in params] + [ln for _, _, ln in obstacles])
        worst = np.array([p.worst_decel for p in params] + [0.0] * len(obstacles))
        static = np.array([False] * n + [True] * len(obstacles))
        speed = np.array([st.speed for st in starts] + [0.0] * len(obstacles))
        ego = np.array([k for k, st in enumerate(starts) if st.kind == "av"], dtype=np.int64)
        ones = np.ones(ego.size)
        view = StepView(
            s,
            road_lane,
            speed,
            length,
            worst,
            static,
            ~static,
            ego,
            ones * self.av.accel,
            ones * self.av.decel,
            speed[ego],
            float(lm.road.barriers[0]),
        )
        settled = self.failsafe.start_speeds(view)
        out = list(starts)
        for k, row in enumerate(ego.tolist()):
            if settled[k] < 0:
                raise ScenarioError(
                    f"scenario '{sc.name}': an AV starts {s[row]:.1f} m along lane {road_lane[row]} with no "
                    "fail-safe even standing (spawn.min_spacing too small for the AVs' length and the shield's margin)"
                )
            # down to the mm/s SUMO takes (sim.add_vehicle), never up
            out[row] = starts[row]._replace(speed=min(starts[row].speed, math.floor(float(settled[k]) * 1000) / 1000))
        return out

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
