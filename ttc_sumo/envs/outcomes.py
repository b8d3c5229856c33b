"""How an AV leaves the episode: it ``arrived`` (entered the off-ramp), ``crashed`` (physical
contact, as collider or victim, or its front reached the end of the acceleration lane) or
``missed`` the exit (it would pass the end of the deceleration lane in a main lane: rerouted
downstream and driven on by SUMO). Every AV that left is handed to SUMO or removed."""

from __future__ import annotations

from ttc_sumo.envs.episode import Episode
from ttc_sumo.envs.metrics import EpisodeMetrics
from ttc_sumo.road.lanes import LaneMap
from ttc_sumo.road.scenario import Scenario
from ttc_sumo.sim.simulation import SumoSimulation
from ttc_sumo.state.readings import VehicleReadings

BARRIER_TOLERANCE = 1.0  # m: an AV's front this close to the acceleration lane's end has hit it
CRASHED, ARRIVED, MISSED = "crashed", "arrived", "missed"


class Outcomes:
    """Decides and carries out the AVs' outcomes (see the module docstring).

    Args:
        sim: the SUMO adapter.
        lane_map: the net's lanes in the road frame.
        scenario: the scenario (decision period, AV acceleration).
        barrier_crashes: an AV at the end of the acceleration lane has crashed (policy AVs
            without SUMO's safety: SUMO would hold them there with an emergency stop).
    """

    def __init__(self, sim: SumoSimulation, lane_map: LaneMap, scenario: Scenario, barrier_crashes: bool) -> None:
        self.sim = sim
        self.lane_map = lane_map
        self.period = scenario.decision_period
        self.av_accel = scenario.autonomous.vehicle.accel
        self.barrier_crashes = barrier_crashes

    def reroute_missed(
        self, agents: list[str], readings: VehicleReadings, planned_lane: dict[str, int], outcome: dict[str, str]
    ) -> list[str]:
        """An AV in a main lane of ``decel`` that may reach the lane's end before the next
        decision has missed the exit: send it downstream under SUMO's control.

        An AV that is leaving the exit lane by its planned change is rerouted and handed to SUMO
        only after the first step of the decision, once its (immediate) change has happened
        (:meth:`hand_over`): rerouted still in the exit lane, which does not continue downstream,
        SUMO stops it dead at the lane's end when the step's move reaches it (hard seed 5150029:
        30 -> 0 m/s in one step), and handed to SUMO there it may not find a gap in time (hard
        seed 20000011: the AV behind crashed into it). One changing between the main lanes is
        rerouted at once but handed to SUMO only after the first step too: SUMO's own lane changer
        may refuse its pending change (near the end of an edge it checks the gap to the target
        lane's leader on the next edge; variant hard/obstacle_left_lane seed 7100004: the AV stayed
        in its lane, an AV admitted into that lane behind its plan was hit). Returns those AVs."""
        changing: list[str] = []
        for vid in agents:
            lane_id = readings.lane_of(vid)
            if lane_id is None:
                continue
            info = self.lane_map.lanes[lane_id]
            if info.edge != "decel" or planned_lane.get(vid, info.index) == 0:
                continue
            i = readings.index[vid]
            reach = readings.speed[i] * self.period + 0.5 * self.av_accel * self.period**2 + 1.0
            if info.length - readings.pos[i] <= reach:
                if info.index > 0:  # both main lanes go on downstream
                    self.sim.set_route(vid, ("decel", "downstream"))
                if info.index == 0 or vid in planned_lane:
                    changing.append(vid)
                else:
                    self.sim.set_sumo_driven(vid)
                outcome[vid] = MISSED
        return changing

    def hand_over(self, changing: list[str], outcome: dict[str, str]) -> None:
        """After the first step, the missed AVs that were changing lanes (:meth:`reroute_missed`):
        one now in a main lane goes downstream under SUMO; one still in the exit lane or carried
        onto the off-ramp by the step's move (the move comes before the change) drives on and
        arrives."""
        present = set(self.sim.vehicle_ids())
        for vid in changing:
            if vid not in present:
                continue
            lane, _ = self.sim.lane_position(vid)
            info = self.lane_map.lanes[lane]
            if info.edge == "offramp" or (info.edge == "decel" and info.index == 0):
                del outcome[vid]  # still bound for the exit (rerouted only out of lane 0)
                continue
            if info.edge == "decel":  # an exit-lane leaver's first reroute (the others' again)
                self.sim.set_route(vid, ("decel", "downstream"))
            self.sim.set_sumo_driven(vid)

    def collide(self, pairs: list[tuple[str, str]], agents: set[str], outcome: dict[str, str], ep: Episode) -> None:
        """SUMO's collisions of one step: every AV involved crashed, whatever its state, and counts
        once (a driving one as its outcome, also over a miss of this decision; one that had
        already arrived or missed the exit in the metrics at once); every vehicle involved is
        removed, except static obstacles."""
        for pair in pairs:
            for vid in pair:
                if ep.params_of(vid).is_av and vid not in ep.collided:
                    ep.collided.add(vid)
                    if vid in agents:
                        outcome[vid] = CRASHED
                    else:
                        ep.metrics.collisions += 1
                if vid not in ep.obstacles:
                    self.sim.remove(vid)

    def conclude(
        self, agents: list[str], readings: VehicleReadings, outcome: dict[str, str], metrics: EpisodeMetrics
    ) -> None:
        """After the period: AVs gone from SUMO crashed (a collision it reported), AVs on the
        off-ramp arrived (SUMO drives them off), AVs at the barrier crashed."""
        for vid in agents:
            if vid in outcome:
                continue
            i = readings.index.get(vid)
            if i is None:  # removed by a collision that SUMO reported
                outcome[vid] = CRASHED
                continue
            info = self.lane_map.lanes[readings.lanes[i]]
            if info.edge == "offramp":
                outcome[vid] = ARRIVED
                self.sim.set_sumo_driven(vid)
            elif self._at_barrier(info.edge, info.index, info.length, float(readings.pos[i])):
                outcome[vid] = CRASHED
                metrics.barrier += 1
                self.sim.remove(vid)

    def _at_barrier(self, edge: str, index: int, length: float, pos: float) -> bool:
        # A policy AV cannot stop (its lowest target speed is > 0) and SUMO halts it at the lane
        # end with an emergency stop: it hit the barrier. An AV under SUMO's safety (SUMO-driven
        # or guarded) brakes in time and waits there for a gap: no crash. The shield stops its
        # AVs before BARRIER_TOLERANCE.
        return self.barrier_crashes and edge == "accel" and index == 0 and pos >= length - BARRIER_TOLERANCE
