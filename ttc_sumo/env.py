"""PettingZoo ``ParallelEnv`` of the ramp-merge task on SUMO (one agent per AV).

The road: a two-lane main road, an on-ramp joining through an acceleration lane that
ends in a barrier, then a deceleration lane feeding the off-ramp, the goal of every AV
(see :mod:`ttc_sumo.network`). Background traffic is SUMO's (Krauss or IDM, LC2013).

Action:
    ``Discrete(5)`` per AV with highway-env's DiscreteMetaAction indices, see
    :mod:`ttc_sumo.actions`. A missing action counts as IDLE. With ``av_driver="sumo"``
    SUMO drives the AVs (safety on) and actions are ignored.

Observation:
    ``obs="kinematic"``: ``Box(-1, 1, (16, 5))`` of the nearest vehicles, see
    :mod:`ttc_sumo.kinematic`. ``obs="ttc"``: ``Box(0, 1, (3, 3, 10))`` TTC grid, see
    :mod:`ttc_sumo.ttc_observation`.

Safety:
    With ``scs=True`` the proposed actions pass through the safety check system before
    SUMO executes them; ``info[agent]["scs"]`` is ``None`` or the record of the
    replacement (proposed, chosen, ttc_before, ttc_after), ``info[agent]["executed_action"]``
    what was executed, and the episode metrics count ``interventions``. With
    ``scs_brake=True`` the executed action may also be the safety-only ``BRAKE`` (5).

Reward:
    Per AV and decision, the sum of the named terms of :class:`~ttc_sumo.scenario.RewardWeights`
    (collision, arrival, speed, lane_change, missed); ``info[agent]["reward_terms"]`` has them.

Episode End:
    An AV leaves (terminated) when it arrives (enters the off-ramp), crashes (any physical
    contact, as collider or victim, or reaching the end of the acceleration lane) or
    misses the exit (it would pass the end of the deceleration lane in a main lane; it
    is rerouted downstream and driven on by SUMO). All remaining AVs are truncated at the
    scenario's ``time_limit``. When the last AV leaves, every info of that step carries
    ``info["episode"]``, the :class:`~ttc_sumo.metrics.EpisodeMetrics`.

Reset:
    ``reset(seed=s)`` fixes the episode (start positions and SUMO's own seed).
    ``options={"placements": [{"kind": "av", "origin": "main", "lane": 0, "pos": 50.0,
    "speed": 25.0}, ...]}`` replaces the random start with given vehicles (as many AVs
    as the scenario has). Infos carry each AV's SUMO ``lane`` and road-frame ``position``.
"""

from __future__ import annotations

import functools
import logging
import shutil
import tempfile
from pathlib import Path
from typing import Any, Literal

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ttc_sumo.actions import BRAKE, LANE_DELTA, N_ACTIONS, Action, closest_target_index, next_target_index
from ttc_sumo.kinematic import kinematic_observations
from ttc_sumo.metrics import EpisodeMetrics
from ttc_sumo.network import NetworkFiles, ensure_ramp_net
from ttc_sumo.road_frame import RoadFrame
from ttc_sumo.scenario import Scenario, ScenarioError, load_scenario
from ttc_sumo.scs import SafetyCheck, SafetyLayer
from ttc_sumo.simulation import SumoSimulation
from ttc_sumo.snapshot import TrafficSnapshot
from ttc_sumo.spawn import sample_placements
from ttc_sumo.traffic import write_route_file
from ttc_sumo.ttc_observation import n_bins, ttc_observations

log = logging.getLogger(__name__)

ObsType = Literal["kinematic", "ttc"]
BARRIER_TOLERANCE = 1.0  # m: an AV's front this close to the acceleration lane's end has hit it
KINEMATIC_ROWS = 16
GUI_ZOOM = 450.0  # sumo-gui zoom (%): ~240 m around the tracked AV in a 1280-px view


def make_observation_space(obs: ObsType, ttc_horizon: float = 10.0, ttc_bin_width: float = 1.0) -> spaces.Box:
    """The observation space of one AV for an observation type."""
    if obs == "kinematic":
        return spaces.Box(-1.0, 1.0, (KINEMATIC_ROWS, 5), dtype=np.float32)
    return spaces.Box(0.0, 1.0, (3, 3, n_bins(ttc_horizon, ttc_bin_width)), dtype=np.float32)


class RampMergeEnv(ParallelEnv):
    """Multi-AV ramp merging on SUMO through libsumo.

    Args:
        scenario: a :class:`Scenario`, a shipped scenario name or a YAML path.
        obs: ``"kinematic"`` or ``"ttc"``.
        av_driver: ``"policy"`` (actions drive the AVs, SUMO safety off) or ``"sumo"``
            (SUMO's Krauss/LC2013 drives them with safety on: the rule-based baseline).
        gui: run sumo-gui (needs a display).
        render_mode: ``None`` or ``"human"`` (same as ``gui=True``).
        sumo_args: extra SUMO options (e.g. output files).
        scs: wrap the AVs' actions in the paper's safety check system
            (:class:`~ttc_sumo.scs.SafetyCheck` with ``ttc_threshold``).
        ttc_threshold: SCS threshold (s); an AV whose TTC is below it is re-examined.
        scs_brake: let the SCS also choose the safety-only BRAKE (decelerate to a
            standstill; see :class:`~ttc_sumo.scs.SafetyCheck`); not in the paper.
        safety: your own :class:`~ttc_sumo.scs.SafetyLayer` instead (overrides ``scs``).
        ttc_horizon, ttc_bin_width: TTC look-ahead and bin width (s) of the TTC
            observation and the SCS.
        sumo_output: a directory; episode k then writes SUMO's tripinfo, fcd, collision and ssm
            (TTC/DRAC/PET) outputs to ``sumo_output/episode_<k>/``.
        render_size, render_span: ``rgb_array`` frame size (pixels) and the width (m) of
            the view that follows the AVs.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "name": "ttc_sumo_ramp_merge_v0", "is_parallelizable": True}

    def __init__(
        self,
        scenario: Scenario | str | Path = "simple",
        obs: ObsType = "kinematic",
        av_driver: Literal["policy", "sumo"] = "policy",
        gui: bool = False,
        render_mode: str | None = None,
        sumo_args: tuple[str, ...] | list[str] = (),
        scs: bool = False,
        ttc_threshold: float = 3.0,
        scs_brake: bool = False,
        safety: SafetyLayer | None = None,
        ttc_horizon: float = 10.0,
        ttc_bin_width: float = 1.0,
        sumo_output: str | Path | None = None,
        render_size: tuple[int, int] = (800, 240),
        render_span: float = 240.0,
    ) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if obs not in ("kinematic", "ttc"):
            raise ValueError(f"obs must be 'kinematic' or 'ttc', got {obs!r}")
        if av_driver not in ("policy", "sumo"):
            raise ValueError(f"av_driver must be 'policy' or 'sumo', got {av_driver!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if ttc_threshold <= 0 or ttc_horizon <= 0 or ttc_bin_width <= 0:
            raise ValueError("ttc_threshold, ttc_horizon and ttc_bin_width must be > 0")
        if round(ttc_horizon / ttc_bin_width) < 1:
            raise ValueError(f"ttc_horizon {ttc_horizon} must be at least one ttc_bin_width {ttc_bin_width}")
        if (scs or safety is not None) and av_driver == "sumo":
            raise ValueError("the safety check acts on the policy's actions; it cannot wrap av_driver='sumo'")
        if scs_brake and (not scs or safety is not None):
            raise ValueError(
                "scs_brake extends the built-in safety check: use it with scs=True "
                "(a custom safety layer: pass SafetyCheck(brake=True) as safety instead)"
            )
        default_safety = SafetyCheck(ttc_threshold, ttc_horizon, brake=scs_brake) if scs else None
        self.safety: SafetyLayer | None = safety or default_safety
        self.ttc_horizon = ttc_horizon
        self.ttc_bin_width = ttc_bin_width
        self.obs_type: ObsType = obs
        self.av_driver = av_driver
        self.render_mode = render_mode
        sc = self.scenario
        self.possible_agents = [f"av_{i}" for i in range(sc.n_avs)]
        self.agents: list[str] = []
        self._target_speeds = np.asarray(sc.autonomous.target_speeds, dtype=float)

        files = self._network_files()
        self.frame = RoadFrame.from_net(files.net, self._target_speeds)
        self._check_start_capacity()
        self._tmp = Path(tempfile.mkdtemp(prefix="ttc_sumo_"))
        routes = write_route_file(sc, self._tmp / "traffic.rou.xml")
        self.sim = SumoSimulation(
            files.net,
            [routes],
            step_length=sc.step_length,
            gui=gui or render_mode == "human",
            extra_args=list(sumo_args),
        )
        self._rng: np.random.Generator | None = None
        self.metrics = EpisodeMetrics()
        self.sumo_output = Path(sumo_output).resolve() if sumo_output is not None else None
        self.episode_index = -1
        self.render_size = render_size
        self.render_span = render_span
        self._renderer = None
        self._replaced: set[str] = set()
        self._braking: set[str] = set()  # AVs executing BRAKE (speed 0 commanded)
        self._tracked: str | None = None
        self._closed = False

    # -- construction helpers --------------------------------------------------------

    def _network_files(self) -> NetworkFiles:
        sc = self.scenario
        if sc.net_file is not None:
            return NetworkFiles(sc.net_file.parent, sc.net_file)
        return ensure_ramp_net(sc.network)

    def _check_start_capacity(self) -> None:
        sp = self.scenario.spawn
        for origin, lane in (("main", "upstream_0"), ("ramp", "onramp_0")):
            length = self._start_length(origin)
            n = getattr(self.scenario.autonomous, origin) + getattr(self.scenario.environmental, origin)
            lanes = self.frame.lanes[lane].n_lanes
            cap = lanes * (int(np.floor((length - 2 * sp.margin) / sp.min_spacing)) + 1)
            if n > cap:
                raise ScenarioError(
                    f"scenario '{self.scenario.name}': {n} vehicles start on the {origin} road but its "
                    f"start edge fits {cap} (spawn.min_spacing, spawn.margin)"
                )

    def _start_length(self, origin: str) -> float:
        g = self.scenario.network
        lane = "upstream_0" if origin == "main" else "onramp_0"
        nominal = g.upstream_length if origin == "main" else g.ramp_length
        return (
            min(self.frame.lanes[lane].length, nominal)
            if self.scenario.net_file is None
            else self.frame.lanes[lane].length
        )

    # -- spaces ----------------------------------------------------------------------

    @functools.cache
    def observation_space(self, agent: str) -> spaces.Box:
        return make_observation_space(self.obs_type, self.ttc_horizon, self.ttc_bin_width)

    @functools.cache
    def action_space(self, agent: str) -> spaces.Discrete:
        return spaces.Discrete(N_ACTIONS)

    # -- episode ---------------------------------------------------------------------

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if self._closed:
            raise RuntimeError("this environment is closed; create a new one")
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        rng = self._rng
        sc = self.scenario
        self.episode_index += 1
        self.sim.start(seed=int(rng.integers(0, 2**31 - 1)), extra_args=self._output_args())
        origins = {
            "main": (sc.autonomous.main, sc.environmental.main),
            "ramp": (sc.autonomous.ramp, sc.environmental.ramp),
        }
        geometry = {
            "main": (self.frame.lanes["upstream_0"].n_lanes, self._start_length("main")),
            "ramp": (1, self._start_length("ramp")),
        }
        placements = sample_placements(origins, geometry, sc.spawn.margin, sc.spawn.min_spacing, rng)
        speeds = {"main": sc.spawn.main_speed, "ramp": sc.spawn.ramp_speed}
        starts = [(p.kind, p.origin, p.lane, p.pos, speeds[p.origin]) for p in placements]
        if options and "placements" in options:
            starts = self._custom_starts(options["placements"])
        self._spec: dict[str, tuple[float, float, float, float, bool, bool]] = {}
        av_spec, env_spec = sc.autonomous.vehicle, sc.environmental.vehicle
        n_av = n_env = 0
        self._target: dict[str, int] = {}
        for kind, origin, lane, pos, speed in starts:
            if kind == "av":
                vid = f"av_{n_av}"
                n_av += 1
                self.sim.add_vehicle(vid, f"av_{origin}", "av", lane, pos, speed)
                self._spec[vid] = (av_spec.length, av_spec.accel, av_spec.decel, av_spec.max_speed, True, False)
                self._target[vid] = closest_target_index(speed, self._target_speeds)
            else:
                vid = f"env_{n_env}"
                n_env += 1
                self.sim.add_vehicle(vid, f"env_{origin}", "env", lane, pos, speed)
                self._spec[vid] = (env_spec.length, env_spec.accel, env_spec.decel, env_spec.max_speed, False, False)
        self._obstacles = set()
        for k, ob in enumerate(sc.obstacles):
            vid = f"obstacle_{k}"
            self.sim.add_vehicle(vid, "obstacle", f"obstacle_{k}", ob.lane, ob.position, 0.0)
            self._spec[vid] = (ob.length, 1.0, 1.0, 0.0, False, True)
            self._obstacles.add(vid)
        self.sim.step()  # inserts everything (insertion checks are off)
        missing = set(self._spec) - set(self.sim.vehicle_ids())
        if missing:
            raise RuntimeError(f"SUMO did not insert {sorted(missing)}; check the spawn settings")
        for vid in self._obstacles:
            self.sim.hold(vid)
        for vid in self.possible_agents:
            if self.av_driver == "policy":
                self.sim.set_manual(vid)
                self.sim.set_speed(vid, float(self._target_speeds[self._target[vid]]))
        self._t0 = self.sim.time
        self.agents = list(self.possible_agents)
        self._replaced = set()
        self._braking = set()
        self._tracked = None
        if self.sim.gui:
            self.sim.gui_zoom(GUI_ZOOM)
            self._follow_in_gui()
        self.metrics = EpisodeMetrics()
        self._read_state()
        obs = self._observe(self.agents)
        infos = {a: self._where(a) for a in self.agents}
        return obs, infos

    def _custom_starts(self, items: list[dict[str, Any]]) -> list[tuple[str, str, int, float, float]]:
        """Validate ``options["placements"]``: dicts with kind (av|env), origin (main|ramp),
        lane (index on the start edge), pos (m) and speed (m/s)."""
        out = []
        for i, item in enumerate(items):
            extra = set(item) - {"kind", "origin", "lane", "pos", "speed"}
            if extra:
                raise ValueError(f"placements[{i}]: unknown keys {sorted(extra)}")
            kind, origin = item.get("kind"), item.get("origin", "main")
            if kind not in ("av", "env") or origin not in ("main", "ramp"):
                raise ValueError(f"placements[{i}]: kind must be av|env and origin main|ramp, got {kind!r}, {origin!r}")
            lane = int(item.get("lane", 0))
            n_lanes = self.frame.lanes["upstream_0" if origin == "main" else "onramp_0"].n_lanes
            if not 0 <= lane < n_lanes:
                raise ValueError(f"placements[{i}]: lane {lane} does not exist on the {origin} start edge")
            pos = float(item["pos"])
            if not 0 <= pos <= self._start_length(origin):
                raise ValueError(f"placements[{i}]: pos {pos} is outside the {origin} start edge")
            out.append((kind, origin, lane, pos, float(item.get("speed", 0.0))))
        n_av = sum(1 for o in out if o[0] == "av")
        if n_av != len(self.possible_agents):
            raise ValueError(f"placements: {n_av} AVs given but the scenario has {len(self.possible_agents)}")
        return out

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise RuntimeError("step() called with no AV left; call reset() first")
        sc = self.scenario
        proposed = {a: self._validate_action(a, actions.get(a, int(Action.IDLE))) for a in self.agents}
        executed = dict(proposed)
        records = self._safety_check(proposed, executed) if self.safety is not None else {}
        if self.sim.gui:
            self._show_interventions(set(records))
        self._replaced = set(records)
        lane_changed = dict.fromkeys(self.agents, False)
        if self.av_driver == "policy":
            for a in self.agents:
                lane_changed[a] = self._apply(a, executed[a])
        outcome: dict[str, str] = {}
        self._reroute_missed(executed, outcome)
        for _ in range(sc.steps_per_decision):
            for pair in self.sim.step():
                for vid in pair:
                    if vid in lane_changed and vid not in outcome:
                        outcome[vid] = "crashed"
                    if vid not in self._obstacles:
                        self.sim.remove(vid)
        self._read_state()
        self._detect_arrivals_and_barrier(outcome)

        self.metrics.steps += 1
        self.metrics.sim_time = self.sim.time - self._t0
        truncate = self.metrics.sim_time >= sc.time_limit - 1e-9
        w = sc.reward
        v_lo, v_hi = self._target_speeds[0], self._target_speeds[-1]
        rewards, terms, truncs, infos = {}, {}, {}, {}
        for a in self.agents:
            result = outcome.get(a)
            speed = self._speed_of(a) if result != "crashed" else 0.0
            if result != "crashed":
                self.metrics.speed_sum += speed
                self.metrics.speed_samples += 1
            scaled = float(np.clip((speed - v_lo) / (v_hi - v_lo), 0.0, 1.0)) if v_hi > v_lo else 1.0
            parts = {
                "collision": w.collision if result == "crashed" else 0.0,
                "arrival": w.arrival if result == "arrived" else 0.0,
                "speed": w.speed * scaled if result != "crashed" else 0.0,
                "lane_change": w.lane_change if lane_changed[a] else 0.0,
                "missed": w.missed if result == "missed" else 0.0,
            }
            rewards[a] = float(sum(parts.values()))
            terms[a] = result is not None
            truncs[a] = truncate and result is None
            infos[a] = {
                "reward_terms": parts,
                "proposed_action": proposed[a],
                "executed_action": executed[a],
                "scs": records.get(a),
                "outcome": result or ("timeout" if truncs[a] else "driving"),
                **self._where(a),
            }
            if result == "crashed":
                self.metrics.collisions += 1
            elif result == "arrived":
                self.metrics.arrivals += 1
            elif result == "missed":
                self.metrics.missed += 1
            elif truncs[a]:
                self.metrics.timeouts += 1
        obs = self._observe(self.agents)
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        if self.sim.gui:
            self._follow_in_gui()
        if not self.agents:
            final = self.metrics.as_dict()
            for a in infos:
                infos[a]["episode"] = final
        return obs, rewards, terms, truncs, infos

    # -- actions ---------------------------------------------------------------------

    def _validate_action(self, agent: str, action: Any) -> int:
        try:
            a = int(action)
        except (TypeError, ValueError):
            raise ValueError(f"action for {agent} must be an int in 0..{N_ACTIONS - 1}, got {action!r}") from None
        if not 0 <= a < N_ACTIONS or a != action:
            raise ValueError(f"action for {agent} must be an int in 0..{N_ACTIONS - 1}, got {action!r}")
        return a

    def _safety_check(self, proposed: dict[str, int], executed: dict[str, int]) -> dict[str, dict[str, Any]]:
        """Replace risky actions in ``executed``; return per replaced AV its record."""
        assert self.safety is not None
        idx = {a: self._index[a] for a in proposed if a in self._index}
        result = self.safety.check(self.snapshot(), self.frame.road, {i: proposed[a] for a, i in idx.items()})
        replaced = result.replaced
        records = {}
        for a, i in idx.items():
            executed[a] = int(result.executed.get(i, proposed[a]))
            if i in replaced:
                r = replaced[i]
                records[a] = {
                    "proposed": r.proposed,
                    "chosen": r.chosen,
                    "ttc_before": float(r.ttc_before),
                    "ttc_after": float(r.ttc_after),
                }
        self.metrics.interventions += len(records)
        return records

    def _apply(self, vid: str, action: int) -> bool:
        """Send ``action`` to SUMO; True if it changed lanes."""
        if action == BRAKE:
            self.sim.set_speed(vid, 0.0)  # at most decel (speed mode 6), held until released
            self._braking.add(vid)
            return False
        changed = False
        delta = int(LANE_DELTA[action])
        lane_id = self._lane_of(vid)
        if delta and lane_id is not None:
            info = self.frame.lanes[lane_id]
            target = info.index + delta
            if 0 <= target < info.n_lanes:
                self.sim.change_lane(vid, target)
                self._planned_lane[vid] = target
                changed = True
        new = next_target_index(self._target[vid], action, len(self._target_speeds))
        if new != self._target[vid] or vid in self._braking:
            self._braking.discard(vid)
            self._target[vid] = new
            self.sim.set_speed(vid, float(self._target_speeds[new]))
        return changed

    def _reroute_missed(self, executed: dict[str, int], outcome: dict[str, str]) -> None:
        """An AV in a main lane of ``decel`` that may reach the lane's end before the next
        decision has missed the exit: send it downstream under SUMO's control."""
        period = self.scenario.decision_period
        accel = self.scenario.autonomous.vehicle.accel
        for vid in self.agents:
            lane_id = self._lane_of(vid)
            if lane_id is None:
                continue
            info = self.frame.lanes[lane_id]
            if info.edge != "decel":
                continue
            lane_index = self._planned_lane.get(vid, info.index)
            if lane_index == 0:
                continue
            i = self._index[vid]
            v = self._speed[i]
            reach = v * period + 0.5 * accel * period**2 + 1.0
            if info.length - self._pos[i] <= reach:
                self.sim.set_route(vid, ("decel", "downstream"))
                self.sim.set_sumo_driven(vid)
                outcome[vid] = "missed"

    def _detect_arrivals_and_barrier(self, outcome: dict[str, str]) -> None:
        present = self._index
        for vid in self.agents:
            if vid in outcome:
                continue
            if vid not in present:  # removed by a collision that SUMO reported
                outcome[vid] = "crashed"
                continue
            info = self.frame.lanes[self._lanes[present[vid]]]
            if info.edge == "offramp":
                outcome[vid] = "arrived"
                self.sim.set_sumo_driven(vid)
            elif (
                # A policy AV cannot stop (its lowest target speed is > 0) and SUMO halts it
                # at the lane end with an emergency stop: it hit the barrier. A SUMO-driven
                # AV (safety on) brakes in time and waits there for a gap: no crash.
                self.av_driver == "policy"
                and info.edge == "accel"
                and info.index == 0
                and self._pos[present[vid]] >= info.length - BARRIER_TOLERANCE
            ):
                outcome[vid] = "crashed"
                self.metrics.barrier += 1
                self.sim.remove(vid)

    # -- state -----------------------------------------------------------------------

    def _read_state(self) -> None:
        """Read every vehicle once per decision."""
        ids = self.sim.vehicle_ids()
        self._ids = ids
        self._index = {vid: i for i, vid in enumerate(ids)}
        self._lanes, self._pos, self._speed = self.sim.read_lanes(ids)
        self._s, self._road_lane = self.frame.locate(self._lanes, self._pos)
        self._planned_lane: dict[str, int] = {}
        self._snapshot: TrafficSnapshot | None = None
        if self.obs_type == "kinematic" or self.render_mode == "rgb_array":
            self._xy, self._heading = self.sim.read_xy(ids)
            heading = self._heading
            self._vel = self._speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)

    def _where(self, vid: str) -> dict[str, Any]:
        """SUMO lane id and road-frame position of ``vid`` (None once it has gone)."""
        i = self._index.get(vid)
        if i is None:
            return {"lane": None, "position": None}
        return {"lane": self._lanes[i], "position": float(self._s[i])}

    def _lane_of(self, vid: str) -> str | None:
        i = self._index.get(vid)
        return None if i is None else self._lanes[i]

    def _speed_of(self, vid: str) -> float:
        i = self._index.get(vid)
        return 0.0 if i is None else float(self._speed[i])

    def snapshot(self) -> TrafficSnapshot:
        """The road-frame state of the last decision (built lazily, once per decision)."""
        if self._snapshot is None:
            ids = self._ids
            spec = np.array([self._spec.get(v, self._spec_default(v)) for v in ids], dtype=float).reshape(len(ids), 6)
            target = np.array([self._target.get(v, -1) for v in ids], dtype=np.int64)
            self._snapshot = TrafficSnapshot(
                ids=tuple(ids),
                s=self._s,
                lane=self._road_lane,
                speed=self._speed,
                length=spec[:, 0],
                accel=spec[:, 1],
                decel=spec[:, 2],
                max_speed=spec[:, 3],
                is_av=spec[:, 4].astype(bool),
                is_static=spec[:, 5].astype(bool),
                target_index=target,
            )
        return self._snapshot

    def _spec_default(self, vid: str) -> tuple[float, float, float, float, bool, bool]:
        v = self.scenario.environmental.vehicle
        return (v.length, v.accel, v.decel, v.max_speed, False, False)

    def _observe(self, agents: list[str]) -> dict[str, np.ndarray]:
        space = self.observation_space(self.possible_agents[0])
        out = {a: np.zeros(space.shape, dtype=np.float32) for a in agents}
        idx = [self._index[a] for a in agents if a in self._index]
        live = [a for a in agents if a in self._index]
        if not live:
            return out
        ego = np.array(idx)
        if self.obs_type == "kinematic":
            arr = kinematic_observations(
                self._xy, self._vel, self._s, ego, rows=KINEMATIC_ROWS, road_length=self.frame.end_s
            )
        else:
            arr = ttc_observations(self.snapshot(), self.frame.road, ego, self.ttc_horizon, self.ttc_bin_width)
        for a, o in zip(live, arr, strict=True):
            out[a] = o
        return out

    # -- misc ------------------------------------------------------------------------

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: a top-down frame ``(H, W, 3)`` uint8 of the last decision, the view
        following the AVs (AVs green, environmental blue, obstacles red, an AV whose action
        the SCS replaced orange). ``"human"``: sumo-gui shows it live; returns None."""
        if self.render_mode != "rgb_array":
            return None
        from ttc_sumo import render as rd

        if self._renderer is None:
            self._renderer = rd.TopDownRenderer(self.sim.net, *self.render_size)
        ids = self._ids
        avs = [self._index[a] for a in self.agents if a in self._index] or list(range(len(ids)))
        center = float(np.mean(self._xy[avs, 0])) if len(ids) else self.frame.end_s / 2
        self._renderer.follow(center, self.render_span, (-40.0, 8.0))
        colors = np.empty((len(ids), 3), dtype=np.uint8)
        length = np.empty(len(ids))
        for i, vid in enumerate(ids):
            spec = self._spec.get(vid) or self._spec_default(vid)
            length[i] = spec[0]
            colors[i] = (
                rd.SCS_ORANGE
                if vid in self._replaced
                else rd.AV_GREEN
                if spec[4]
                else rd.OBSTACLE_RED
                if spec[5]
                else rd.ENV_BLUE
            )
        return self._renderer.render(self._xy, self._heading, length, 1.8, colors)

    def _output_args(self) -> list[str]:
        if self.sumo_output is None:
            return []
        d = self.sumo_output / f"episode_{self.episode_index}"
        d.mkdir(parents=True, exist_ok=True)
        return [
            "--tripinfo-output",
            str(d / "tripinfo.xml"),
            "--collision-output",
            str(d / "collisions.xml"),
            "--fcd-output",
            str(d / "fcd.xml"),
            "--device.ssm.probability",
            "1",
            "--device.ssm.measures",
            "TTC DRAC PET",
            "--device.ssm.thresholds",
            "10 3 2",
            "--device.ssm.range",
            "100",
            "--device.ssm.file",
            str(d / "ssm.xml"),
        ]

    def _show_interventions(self, replaced: set[str]) -> None:
        from ttc_sumo.render import AV_GREEN, SCS_ORANGE

        for vid in replaced | self._replaced:
            if vid in self.agents and vid in self._index:  # not crashed or gone since
                rgb = SCS_ORANGE if vid in replaced else AV_GREEN
                self.sim.set_color(vid, (*(int(c) for c in rgb), 255))

    def _follow_in_gui(self) -> None:
        if self._tracked not in self.agents and self.agents:
            self._tracked = self.agents[0]
            self.sim.gui_track(self._tracked)

    def vehicle_states(self) -> dict[str, list]:
        """The vehicles as read at the last decision: ids, SUMO lanes, lane positions,
        speeds and road-frame positions (for traces)."""
        return {
            "ids": list(self._ids),
            "lane": list(self._lanes),
            "pos": [round(float(x), 6) for x in self._pos],
            "speed": [round(float(x), 6) for x in self._speed],
            "s": [round(float(x), 6) for x in self._s],
        }

    def close(self) -> None:
        """Stop SUMO and delete temporary files. Idempotent."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        self.sim.close()
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass
