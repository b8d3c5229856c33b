"""PettingZoo ``ParallelEnv`` of the ramp-merge task on SUMO (one agent per AV)."""

from __future__ import annotations

import logging
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.envs.metrics import EPISODE_METRICS, EpisodeMetrics
from ttc_sumo.observations import needs_positions, observe
from ttc_sumo.road.lanes import RoadFrame
from ttc_sumo.road.network import NetworkFiles, ensure_ramp_net
from ttc_sumo.road.scenario import Scenario, load_scenario
from ttc_sumo.road.spawn import Start, check_start_capacity, custom_starts, random_starts, start_edges
from ttc_sumo.road.traffic import write_route_file
from ttc_sumo.safety.base import Following, SafetyLayer, Supervisor
from ttc_sumo.safety.scs import SafetyCheck
from ttc_sumo.safety.shield import Shield
from ttc_sumo.sim.simulation import SumoSimulation
from ttc_sumo.state.actions import BRAKE, LANE_DELTA, N_ACTIONS, Action, closest_target_index, next_target_index
from ttc_sumo.state.readings import VehicleFrame, VehicleParams
from ttc_sumo.state.snapshot import TrafficSnapshot

log = logging.getLogger(__name__)

BARRIER_TOLERANCE = 1.0  # m: an AV's front this close to the acceleration lane's end has hit it
GUI_ZOOM = 450.0  # sumo-gui zoom (%): ~240 m around the tracked AV in a 1280-px view
LEADER_LOOKAHEAD = 250.0  # m: how far along its route an AV's leader is looked for between decisions
Obs = dict[str, np.ndarray]
Infos = dict[str, dict[str, Any]]


class RampMergeEnv(ParallelEnv[str, np.ndarray, int]):
    """Multi-AV ramp merging on SUMO through libsumo.

    The road: a two-lane main road, an on-ramp joining through an acceleration lane that
    ends in a barrier, then a deceleration lane feeding the off-ramp, the goal of every AV
    (see :mod:`ttc_sumo.road.network`). Background traffic is SUMO's (Krauss or IDM, LC2013).

    Action Space:
        ``Discrete(5)`` per AV with highway-env's DiscreteMetaAction indices, see
        :mod:`ttc_sumo.state.actions`. A missing action counts as IDLE. With ``av_driver="sumo"``
        SUMO drives the AVs (safety on) and actions are ignored.

    Observation Space:
        ``obs="kinematic"``: ``Box(-1, 1, (16, 5))`` of the nearest vehicles, see
        :mod:`ttc_sumo.observations.kinematic`. ``obs="ttc"``: ``Box(0, 1, (3, 3, 10))`` TTC grid, see
        :mod:`ttc_sumo.observations.ttc_grid`.

    Safety:
        With ``safety="scs"`` the proposed actions pass through the paper's safety check
        system before SUMO executes them (``"scs-brake"``: it may also choose the
        safety-only ``BRAKE``, 5); ``info[agent]["scs"]`` is the record of the replacement
        (proposed, chosen, ttc_before, ttc_after, kind), ``{}`` when the action was kept (one
        type in every step, so vector envs can merge infos), ``info[agent]["executed_action"]``
        what was executed, and the episode metrics count ``interventions``.

    Rewards:
        Per AV and decision, the sum of the named terms of :class:`~ttc_sumo.road.scenario.RewardWeights`
        (collision, arrival, speed, lane_change, missed); ``info[agent]["reward_terms"]`` has them.

    Episode End:
        An AV leaves (terminated) when it arrives (enters the off-ramp), crashes (any physical
        contact, as collider or victim, or reaching the end of the acceleration lane) or
        misses the exit (it would pass the end of the deceleration lane in a main lane; it
        is rerouted downstream and driven on by SUMO). All remaining AVs are truncated at the
        scenario's ``time_limit``. When the last AV leaves, every info of that step carries
        ``info["episode_metrics"]``, the :class:`~ttc_sumo.envs.metrics.EpisodeMetrics` as a dict
        (not ``info["episode"]``: that key belongs to Gymnasium's ``RecordEpisodeStatistics``
        and SB3's ``Monitor``).

    Reset:
        ``reset(seed=s)`` fixes the episode (start positions and SUMO's own seed); with
        ``config.reset="fast"`` SUMO is not reloaded and only the start positions are
        fixed by the seed (see :class:`~ttc_sumo.envs.config.EnvConfig`; ``sumo_output``
        still reloads per episode).
        ``options={"placements": [{"kind": "av", "origin": "main", "lane": 0, "pos": 50.0,
        "speed": 25.0}, ...]}`` replaces the random start with given vehicles (as many AVs
        as the scenario has). Infos carry each AV's SUMO ``lane`` and road-frame ``position``.

    Args:
        scenario: a :class:`Scenario`, a shipped scenario name or a YAML path.
        config: the :class:`~ttc_sumo.envs.config.EnvConfig` (observation, AV driver,
            safety layer and its parameters).
        gui: run sumo-gui (needs a display); ``gui_delay``: ms it waits per SUMO step.
        render_mode: ``None``, ``"human"`` (same as ``gui=True``) or ``"rgb_array"``.
        sumo_args: extra SUMO options.
        sumo_output: a directory; episode k then writes SUMO's tripinfo, fcd, collision and ssm
            (TTC/DRAC/PET) outputs to ``sumo_output/episode_<k>/``.
        render_size, render_span: ``rgb_array`` frame size (pixels) and the width (m) of
            the view that follows the AVs.
        safety_layer: your own :class:`~ttc_sumo.safety.scs.SafetyLayer` instead of ``config.safety``.
        **options: :class:`EnvConfig` fields (``obs="ttc", safety="scs", ...``, also the
            flat ``scs=True, scs_brake=...``) on top of ``config``; ``safety=`` may also be
            a :class:`~ttc_sumo.safety.scs.SafetyLayer` object (same as ``safety_layer``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "name": "ttc_sumo_ramp_merge_v0", "is_parallelizable": True}

    def __init__(
        self,
        scenario: Scenario | str | Path = "simple",
        config: EnvConfig | None = None,
        *,
        gui: bool = False,
        render_mode: str | None = None,
        sumo_args: tuple[str, ...] | list[str] = (),
        sumo_output: str | Path | None = None,
        render_size: tuple[int, int] = (960, 270),
        render_span: float = 180.0,
        gui_delay: float = 50.0,
        safety_layer: SafetyLayer | None = None,
        **options: Any,
    ) -> None:
        if not isinstance(options.get("safety", ""), str):
            safety_layer = options.pop("safety")
        self.config = _config(config, options, custom_layer=safety_layer is not None)
        # what a copy is rebuilt from (see __reduce__)
        self._init_args = (scenario, self.config)
        self._init_kwargs = dict(
            gui=gui,
            render_mode=render_mode,
            sumo_args=tuple(sumo_args),
            sumo_output=sumo_output,
            render_size=render_size,
            render_span=render_span,
            gui_delay=gui_delay,
            safety_layer=safety_layer,
        )
        cfg = self.config
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.safety: SafetyLayer | None = safety_layer or _safety_layer(cfg, self.scenario)
        self._supervisor = self.safety if isinstance(self.safety, Supervisor) else None
        _announce_kernels(cfg)
        self._sumo_safety = cfg.safety == "sumo"
        self.render_mode = render_mode
        sc = self.scenario
        self.possible_agents = [f"av_{i}" for i in range(sc.n_avs)]
        self.agents: list[str] = []
        self._observation_space = cfg.observation_space()
        self._action_space = spaces.Discrete(N_ACTIONS)
        self._target_speeds = np.asarray(sc.autonomous.target_speeds, dtype=float)

        files = self._network_files()
        self.frame = RoadFrame.from_net(files.net, self._target_speeds)
        self._start_edges = start_edges(sc, self.frame.lanes)
        check_start_capacity(sc, self._start_edges)
        self._tmp = Path(tempfile.mkdtemp(prefix="ttc_sumo_"))
        routes = write_route_file(sc, self._tmp / "traffic.rou.xml")
        self.sim = SumoSimulation(
            files.net,
            [routes],
            step_length=sc.step_length,
            gui=gui or render_mode == "human",
            gui_delay=gui_delay,
            extra_args=list(sumo_args),
        )
        self._rng: np.random.Generator | None = None
        self.metrics = EpisodeMetrics()
        self.sumo_output = Path(sumo_output).resolve() if sumo_output is not None else None
        self.episode_index = -1
        self.render_size = render_size
        self.render_span = render_span
        self._renderer = None
        # Per episode: every vehicle's parameters, the AVs' target-speed indices, obstacles.
        av = sc.autonomous.vehicle
        self._av_params = VehicleParams(av.length, av.accel, av.decel, av.max_speed, True, False, av.min_gap, False)
        self._params: dict[str, VehicleParams] = {}
        self._target: dict[str, int] = {}
        self._obstacles: set[str] = set()
        self._t0 = 0.0
        # Per decision: the vehicles as read, their snapshot (built on demand), safety marks.
        self._frame = VehicleFrame()
        self._snapshot: TrafficSnapshot | None = None
        self._replaced: set[str] = set()
        self._braking: set[str] = set()  # AVs executing BRAKE (speed 0 commanded)
        self._capped: set[str] = set()  # AVs the supervisor is braking below their command
        self._barrier_watch: set[str] = set()  # AVs that may drive toward the barrier this decision
        self._braked: dict[str, int] = {}  # SUMO steps of this decision each AV was braked
        self._columns: tuple[tuple[str, ...] | None, dict[str, np.ndarray]] = (None, {})  # see _snapshot_of
        self._tracked: str | None = None
        self._closed = False

    # -- options (read-only views of the config) -------------------------------------

    @property
    def obs_type(self) -> str:
        return self.config.obs

    @property
    def av_driver(self) -> str:
        return self.config.av_driver

    @property
    def ttc_horizon(self) -> float:
        return self.config.ttc_horizon

    @property
    def ttc_bin_width(self) -> float:
        return self.config.ttc_bin_width

    def _network_files(self) -> NetworkFiles:
        sc = self.scenario
        if sc.net_file is not None:
            return NetworkFiles(sc.net_file.parent, sc.net_file)
        return ensure_ramp_net(sc.network)

    # -- spaces ----------------------------------------------------------------------

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._action_space

    # -- episode ---------------------------------------------------------------------

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Obs, Infos]:
        if self._closed:
            raise RuntimeError("this environment is closed; create a new one")
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        rng = self._rng
        self.episode_index += 1
        sumo_seed = int(rng.integers(0, 2**31 - 1))  # drawn in both modes: the same start states
        outputs = self._output_args()
        if self.config.reset == "fast" and self.sim.running and not outputs:
            self.sim.clear()
        else:  # per-episode SUMO output files need a reload
            self.sim.start(seed=sumo_seed, extra_args=outputs)
        starts = random_starts(self.scenario, self._start_edges, rng)
        if options and "placements" in options:
            starts = custom_starts(options["placements"], self._start_edges, len(self.possible_agents))
        self._insert(starts)
        self._t0 = self.sim.time
        self.agents = list(self.possible_agents)
        self._replaced = set()
        self._braking = set()
        self._capped = set()
        self._braked = {}
        self._tracked = None
        if self.sim.gui:
            self.sim.gui_zoom(GUI_ZOOM)
            self._follow_in_gui()
        self.metrics = EpisodeMetrics()
        self._read_frame()
        obs = self._observe(self.agents)
        infos = {a: self._where(a) for a in self.agents}
        return obs, infos

    def _insert(self, starts: list[Start]) -> None:
        """Add the vehicles and obstacles, insert them with one SUMO step, take the AVs over."""
        sc = self.scenario
        env = sc.environmental.vehicle
        av_params = self._av_params
        env_params = VehicleParams(
            env.length, env.accel, env.decel, env.max_speed, False, False, env.min_gap, sc.environmental.model == "idm"
        )
        self._params, self._target, self._obstacles = {}, {}, set()
        n_av = n_env = 0
        for kind, origin, lane, pos, speed in starts:
            if kind == "av":
                vid = f"av_{n_av}"
                n_av += 1
                self.sim.add_vehicle(vid, f"av_{origin}", "av", lane, pos, speed)
                self._params[vid] = av_params
                self._target[vid] = closest_target_index(speed, self._target_speeds)
            else:
                vid = f"env_{n_env}"
                n_env += 1
                self.sim.add_vehicle(vid, f"env_{origin}", "env", lane, pos, speed)
                self._params[vid] = env_params
        for k, ob in enumerate(sc.obstacles):
            vid = f"obstacle_{k}"
            self.sim.add_vehicle(vid, "obstacle", f"obstacle_{k}", ob.lane, ob.position, 0.0)
            self._params[vid] = VehicleParams(ob.length, 1.0, 1.0, 0.0, False, True, 0.0, False)
            self._obstacles.add(vid)
        self.sim.step()  # inserts everything (insertion checks are off)
        missing = set(self._params) - set(self.sim.vehicle_ids())
        if missing:
            raise RuntimeError(f"SUMO did not insert {sorted(missing)}; check the spawn settings")
        for vid in self._obstacles:
            self.sim.hold(vid)
        if self.av_driver == "policy":
            for vid in self.possible_agents:
                if self._sumo_safety:
                    self.sim.set_guarded(vid)
                else:
                    self.sim.set_manual(vid)
                self.sim.set_speed(vid, float(self._target_speeds[self._target[vid]]))

    def step(self, actions: dict[str, int]) -> tuple[Obs, dict[str, float], dict[str, bool], dict[str, bool], Infos]:
        """One decision: safety layer, actuation, ``steps_per_decision`` SUMO steps,
        outcomes, rewards, infos (see the class docstring)."""
        if not self.agents:
            raise RuntimeError("step() called with no AV left; call reset() first")
        self.sim.check_live()  # before any SUMO call: another env of this process may own SUMO
        proposed = {a: self._validate_action(a, actions.get(a, int(Action.IDLE))) for a in self.agents}
        executed, records = self._apply_safety(proposed)
        lane_changed, planned_lane = self._apply_actions(executed)
        before = self._frame
        outcome = self._simulate(planned_lane)
        self.metrics.brakings += len(self._braked)
        if self._sumo_safety:  # SUMO changes lanes only when it is safe: count what happened
            lane_changed = {a: changed and self._changed_lane(a, before) for a, changed in lane_changed.items()}
        self.metrics.steps += 1
        self.metrics.sim_time = round(self.sim.time - self._t0, 3)  # SUMO counts whole ms
        truncate = self.metrics.sim_time >= self.scenario.time_limit - 1e-9
        rewards, terms, truncs, infos = {}, {}, {}, {}
        for a in self.agents:
            result = outcome.get(a)
            parts = self._reward_terms(a, result, lane_changed[a])
            rewards[a] = float(sum(parts.values()))
            terms[a] = result is not None
            truncs[a] = truncate and result is None
            self._count_outcome(result, truncs[a])
            infos[a] = {
                "reward_terms": parts,
                "proposed_action": proposed[a],
                "executed_action": executed[a],
                "scs": records.get(a, {}),
                "braked_steps": self._braked.get(a, 0),
                "outcome": result or ("timeout" if truncs[a] else "driving"),
                **self._where(a),
            }
        obs = self._observe(self.agents)
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        if self.sim.gui:
            self._follow_in_gui()
        if not self.agents:
            final = self.metrics.as_dict()
            for a in infos:
                infos[a][EPISODE_METRICS] = final
        return obs, rewards, terms, truncs, infos

    # -- step phases -----------------------------------------------------------------

    def _validate_action(self, agent: str, action: Any) -> int:
        try:
            a = int(action)
        except (TypeError, ValueError):
            raise ValueError(f"action for {agent} must be an int in 0..{N_ACTIONS - 1}, got {action!r}") from None
        if not 0 <= a < N_ACTIONS or a != action:
            raise ValueError(f"action for {agent} must be an int in 0..{N_ACTIONS - 1}, got {action!r}")
        return a

    def _apply_safety(self, proposed: dict[str, int]) -> tuple[dict[str, int], dict[str, dict[str, Any]]]:
        """The actions to execute and, per AV whose action the safety layer replaced, its record."""
        executed = dict(proposed)
        records: dict[str, dict[str, Any]] = {}
        if self.safety is not None:
            index = self._frame.index
            idx = {a: index[a] for a in proposed if a in index}
            result = self.safety.check(self.snapshot(), self.frame.road, {i: proposed[a] for a, i in idx.items()})
            replaced = result.replaced
            for a, i in idx.items():
                executed[a] = int(result.executed.get(i, proposed[a]))
                if i in replaced:
                    r = replaced[i]
                    records[a] = {
                        "proposed": r.proposed,
                        "chosen": r.chosen,
                        "ttc_before": float(r.ttc_before),
                        "ttc_after": float(r.ttc_after),
                        "kind": getattr(r, "kind", "replaced"),
                    }
            self.metrics.interventions += len(records)
            self.metrics.fallbacks += sum(1 for r in records.values() if r["kind"] == "fallback")
        if self.sim.gui:
            self._show_interventions(set(records))
        self._replaced = set(records)
        return executed, records

    def _apply_actions(self, executed: dict[str, int]) -> tuple[dict[str, bool], dict[str, int]]:
        """Send the executed actions to SUMO; per AV whether it changed lanes, and the SUMO
        lane index of those that did."""
        lane_changed = dict.fromkeys(self.agents, False)
        planned_lane: dict[str, int] = {}
        if self.av_driver == "policy":
            for a in self.agents:
                if a in self._capped and executed[a] != BRAKE:  # lift the last step's braking
                    self.sim.set_speed(a, float(self._target_speeds[self._target[a]]))
                target = self._apply(a, executed[a])
                if target is not None:
                    planned_lane[a] = target
                    lane_changed[a] = True
        self._capped = set()
        self._braked = {}
        if self._supervisor is not None:
            self._barrier_watch = self._near_barrier(planned_lane)
        return lane_changed, planned_lane

    def _apply(self, vid: str, action: int) -> int | None:
        """Send ``action`` to SUMO; the target lane index if it changed lanes."""
        if action == BRAKE:
            self.sim.set_speed(vid, 0.0)  # at most decel (speed mode 6), held until released
            self._braking.add(vid)
            return None
        target_lane = None
        delta = int(LANE_DELTA[action])
        lane_id = self._frame.lane_of(vid)
        if delta and lane_id is not None:
            info = self.frame.lanes[lane_id]
            target = info.index + delta
            if 0 <= target < info.n_lanes:
                # SUMO's safety may hold the change back: keep asking for the whole decision
                hold = self.scenario.decision_period - self.sim.step_length if self._sumo_safety else None
                self.sim.change_lane(vid, target, hold)
                target_lane = target
        new = next_target_index(self._target[vid], action, len(self._target_speeds))
        if new != self._target[vid] or vid in self._braking:
            self._braking.discard(vid)
            self._target[vid] = new
            self.sim.set_speed(vid, float(self._target_speeds[new]))
        return target_lane

    def _simulate(self, planned_lane: dict[str, int]) -> dict[str, str]:
        """Run the SUMO steps of one decision; the outcome of every AV that left
        (``missed``, ``crashed``, ``arrived``). Reads the new frame."""
        outcome: dict[str, str] = {}
        # under SUMO's safety a requested change may not happen: only the lane it is in counts
        changing = self._reroute_missed({} if self._sumo_safety else planned_lane, outcome)
        agents = set(self.agents)
        for k in range(self.scenario.steps_per_decision):
            if self._supervisor is not None:
                self._supervise(outcome)
            for pair in self.sim.step():
                for vid in pair:
                    if vid in agents and vid not in outcome:
                        outcome[vid] = "crashed"
                    if vid not in self._obstacles:
                        self.sim.remove(vid)
            if k == 0 and changing:
                present = set(self.sim.vehicle_ids())
                for vid in changing:
                    if vid in present:
                        self.sim.set_sumo_driven(vid)
        self._read_frame()
        self._detect_arrivals_and_barrier(outcome)
        return outcome

    def _reroute_missed(self, planned_lane: dict[str, int], outcome: dict[str, str]) -> list[str]:
        """An AV in a main lane of ``decel`` that may reach the lane's end before the next
        decision has missed the exit: send it downstream under SUMO's control.

        An AV that is leaving the exit lane by its planned change is handed to SUMO only
        after the first step of the decision, once its (immediate) change has happened: given
        to SUMO still in the exit lane, with a route that does not continue there, SUMO may not
        find the gap to change in time and stops it dead at the lane's end (hard seed 20000011:
        the AV behind crashed into it). Returns those AVs."""
        changing: list[str] = []
        period = self.scenario.decision_period
        accel = self.scenario.autonomous.vehicle.accel
        fr = self._frame
        for vid in self.agents:
            lane_id = fr.lane_of(vid)
            if lane_id is None:
                continue
            info = self.frame.lanes[lane_id]
            if info.edge != "decel" or planned_lane.get(vid, info.index) == 0:
                continue
            i = fr.index[vid]
            reach = fr.speed[i] * period + 0.5 * accel * period**2 + 1.0
            if info.length - fr.pos[i] <= reach:
                self.sim.set_route(vid, ("decel", "downstream"))
                if info.index == 0:
                    changing.append(vid)
                else:
                    self.sim.set_sumo_driven(vid)
                outcome[vid] = "missed"
        return changing

    def _detect_arrivals_and_barrier(self, outcome: dict[str, str]) -> None:
        fr = self._frame
        for vid in self.agents:
            if vid in outcome:
                continue
            i = fr.index.get(vid)
            if i is None:  # removed by a collision that SUMO reported
                outcome[vid] = "crashed"
                continue
            info = self.frame.lanes[fr.lanes[i]]
            if info.edge == "offramp":
                outcome[vid] = "arrived"
                self.sim.set_sumo_driven(vid)
            elif (
                # A policy AV cannot stop (its lowest target speed is > 0) and SUMO halts it
                # at the lane end with an emergency stop: it hit the barrier. An AV under
                # SUMO's safety (SUMO-driven or guarded) brakes in time and waits there for
                # a gap: no crash. The shield stops its AVs before BARRIER_TOLERANCE.
                self.av_driver == "policy"
                and not self._sumo_safety
                and info.edge == "accel"
                and info.index == 0
                and fr.pos[i] >= info.length - BARRIER_TOLERANCE
            ):
                outcome[vid] = "crashed"
                self.metrics.barrier += 1
                self.sim.remove(vid)

    def _supervise(self, outcome: dict[str, str]) -> None:
        """One SUMO step of the supervising safety layer: what each AV has ahead (SUMO's
        leader and the acceleration lane's end), then brake those whose next step would
        break the layer's invariant and release those that no longer need it."""
        assert self._supervisor is not None
        agents = [a for a in self.agents if a not in outcome]
        if not agents:
            return
        sim, dt, p = self.sim, self.sim.step_length, self._av_params
        speed, leaders, gap, lead_speed = sim.following(agents, LEADER_LOOKAHEAD)
        lead = [self._params_of(vid) if vid else p for vid in leaders]
        lead_static = np.array([q.is_static for q in lead], dtype=bool)
        command = np.array([self._command(a) for a in agents])
        desired = np.minimum(np.maximum(command, np.maximum(speed - p.decel * dt, 0.0)), speed + p.accel * dt)
        ones = np.ones(len(agents))
        safe = self._supervisor.supervise(
            Following(
                gap + p.min_gap,
                speed,
                ones * p.accel,
                ones * p.decel,
                desired,
                np.where(lead_static, 0.0, lead_speed),
                np.array([q.decel for q in lead]),
                lead_static,
                self._barrier_gaps(agents),
            )
        )
        for k, a in enumerate(agents):
            if safe[k] < desired[k] - 1e-9:
                sim.set_speed(a, float(safe[k]))
                if a not in self._capped and sim.gui:
                    from ttc_sumo.viz.render import BRAKED_MAGENTA

                    self._color(a, BRAKED_MAGENTA)
                self._capped.add(a)
                self._braked[a] = self._braked.get(a, 0) + 1
            elif a in self._capped:
                sim.set_speed(a, float(command[k]))
                self._capped.discard(a)

    def _barrier_gaps(self, agents: list[str]) -> np.ndarray:
        """Distance from each AV's front to the end of the acceleration lane if it is on the
        ramp or in that lane (read for the AVs that may be there this decision), else inf."""
        gaps = np.full(len(agents), np.inf)
        if self._barrier_watch:
            end = float(self.frame.road.barriers[0])
            for k, a in enumerate(agents):
                if a in self._barrier_watch:
                    lane, pos = self.sim.lane_position(a)
                    info = self.frame.lanes[lane]
                    if info.road_lane == 0 and info.edge in ("onramp", "accel"):
                        gaps[k] = end - (info.offset + pos)
        return gaps

    def _command(self, agent: str) -> float:
        """The speed the AV's executed action commands (0 while it brakes)."""
        return 0.0 if agent in self._braking else float(self._target_speeds[self._target[agent]])

    def _near_barrier(self, planned_lane: dict[str, int]) -> set[str]:
        """AVs that are, or will be after their lane change, in lane 0 before the barrier."""
        fr, barrier = self._frame, float(self.frame.road.barriers[0])
        out = set()
        for a in self.agents:
            i = fr.index.get(a)
            if i is None or fr.s[i] > barrier:
                continue
            info = self.frame.lanes[fr.lanes[i]]
            if fr.road_lane[i] == 0 or (info.edge == "accel" and planned_lane.get(a) == 0):
                out.add(a)
        return out

    def _changed_lane(self, agent: str, before: VehicleFrame) -> bool:
        i, j = before.index.get(agent), self._frame.index.get(agent)
        return i is not None and j is not None and int(before.road_lane[i]) != int(self._frame.road_lane[j])

    def _reward_terms(self, agent: str, result: str | None, lane_changed: bool) -> dict[str, float]:
        """The paper's reward terms of one AV for this decision (and its speed sample)."""
        w = self.scenario.reward
        crashed = result == "crashed"
        speed = 0.0 if crashed else self._frame.speed_of(agent)
        if not crashed:
            self.metrics.add_speed(speed)
        v_lo, v_hi = self._target_speeds[0], self._target_speeds[-1]
        scaled = min(max(float((speed - v_lo) / (v_hi - v_lo)), 0.0), 1.0) if v_hi > v_lo else 1.0
        return {
            "collision": w.collision if crashed else 0.0,
            "arrival": w.arrival if result == "arrived" else 0.0,
            "speed": 0.0 if crashed else w.speed * scaled,
            "lane_change": w.lane_change if lane_changed else 0.0,
            "missed": w.missed if result == "missed" else 0.0,
        }

    def _count_outcome(self, result: str | None, truncated: bool) -> None:
        m = self.metrics
        if result == "crashed":
            m.collisions += 1
        elif result == "arrived":
            m.arrivals += 1
        elif result == "missed":
            m.missed += 1
        elif truncated:
            m.timeouts += 1

    # -- state -----------------------------------------------------------------------

    def _read_frame(self) -> None:
        """Read every vehicle once per decision."""
        ids = self.sim.vehicle_ids()
        lanes, pos, speed = self.sim.read_lanes(ids)
        s, road_lane = self.frame.locate(lanes, pos)
        xy = heading = None
        if needs_positions(self.config) or self.render_mode == "rgb_array":
            xy, heading = self.sim.read_xy(ids)
        self._frame = VehicleFrame(tuple(ids), tuple(lanes), pos, speed, s, road_lane, xy, heading)
        self._snapshot = None

    def _where(self, vid: str) -> dict[str, Any]:
        """SUMO lane id and road-frame position of ``vid`` (None once it has gone)."""
        i = self._frame.index.get(vid)
        if i is None:
            return {"lane": None, "position": None}
        return {"lane": self._frame.lanes[i], "position": float(self._frame.s[i])}

    def _params_of(self, vid: str) -> VehicleParams:
        v = self._params.get(vid)
        if v is None:  # not inserted by reset (e.g. added through libsumo by a user)
            e = self.scenario.environmental.vehicle
            idm = self.scenario.environmental.model == "idm"
            v = VehicleParams(e.length, e.accel, e.decel, e.max_speed, False, False, e.min_gap, idm)
        return v

    def snapshot(self) -> TrafficSnapshot:
        """The road-frame state of the last decision (built on demand, once per decision;
        empty before the first reset)."""
        if self._snapshot is None:
            fr = self._frame
            self._snapshot = self._snapshot_of(fr.ids, fr.s, fr.road_lane, fr.speed)
        return self._snapshot

    def _snapshot_of(
        self, ids: tuple[str, ...], s: np.ndarray, road_lane: np.ndarray, speed: np.ndarray
    ) -> TrafficSnapshot:
        if self._columns[0] != ids:  # the vehicles' parameters, rebuilt when the set changes
            spec = np.array([self._params_of(v) for v in ids], dtype=float).reshape(
                len(ids), len(VehicleParams._fields)
            )
            flags = spec[:, [4, 5, 7]].T.astype(bool)  # is_av, is_static, idm
            columns = {
                "length": spec[:, 0].copy(),
                "accel": spec[:, 1].copy(),
                "decel": spec[:, 2].copy(),
                "max_speed": spec[:, 3].copy(),
                "is_av": flags[0].copy(),
                "is_static": flags[1].copy(),
                "min_gap": spec[:, 6].copy(),
                "idm": flags[2].copy(),
            }  # contiguous columns: the compiled kernels take them as they are
            self._columns = (ids, columns)
        target = np.array([self._target.get(v, -1) for v in ids], dtype=np.int64)
        return TrafficSnapshot(ids=ids, s=s, lane=road_lane, speed=speed, target_index=target, **self._columns[1])

    def _observe(self, agents: list[str]) -> Obs:
        index = self._frame.index
        live = [a for a in agents if a in index]
        out: Obs = {}
        if live:
            ego = np.array([index[a] for a in live], dtype=np.int64)
            out = dict(zip(live, observe(self.config, self._frame, self.snapshot, self.frame, ego), strict=True))
        if len(live) < len(agents):  # an AV that left has a zero observation, in the agents' order
            shape = self._observation_space.shape
            out = {a: out[a] if a in out else np.zeros(shape, dtype=np.float32) for a in agents}
        return out

    def vehicle_states(self) -> dict[str, list]:
        """The vehicles as read at the last decision: ids, SUMO lanes, lane positions,
        speeds and road-frame positions (for traces)."""
        fr = self._frame
        return {
            "ids": list(fr.ids),
            "lane": list(fr.lanes),
            "pos": [round(float(x), 6) for x in fr.pos],
            "speed": [round(float(x), 6) for x in fr.speed],
            "s": [round(float(x), 6) for x in fr.s],
        }

    # -- watching --------------------------------------------------------------------

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: a top-down frame ``(H, W, 3)`` uint8 of the last decision. The view
        follows the AVs (``render_span`` metres wide) with the road framed below a legend band:
        AVs green, background vehicles blue, obstacles red, an AV whose action the safety layer
        replaced orange, one the shield braked magenta; the sim time, and each AV's speed (m/s)
        above it. ``"human"``: sumo-gui shows it live; returns None."""
        if self.render_mode != "rgb_array":
            return None
        from ttc_sumo.viz import render as rd

        if self._renderer is None:
            self._renderer = rd.TopDownRenderer(self.sim.net, *self.render_size)
        fr = self._frame
        ids = fr.ids
        xy = fr.xy if fr.xy is not None else np.zeros((0, 2))
        heading = fr.heading if fr.heading is not None else np.zeros(0)
        avs = [fr.index[a] for a in self.agents if a in fr.index] or list(range(len(ids)))
        center = float(np.mean(xy[avs, 0])) if len(ids) else self.frame.end_s / 2
        self._renderer.follow(center, self.render_span, self._framed_y_range(center))
        colors = np.empty((len(ids), 3), dtype=np.uint8)
        length = np.empty(len(ids))
        labels = []
        for i, vid in enumerate(ids):
            p = self._params_of(vid)
            length[i] = p.length
            colors[i] = (
                rd.SCS_ORANGE
                if vid in self._replaced
                else rd.BRAKED_MAGENTA
                if vid in self._braked
                else rd.AV_GREEN
                if p.is_av
                else rd.OBSTACLE_RED
                if p.is_static
                else rd.ENV_BLUE
            )
            if p.is_av:
                labels.append(((float(xy[i, 0]), float(xy[i, 1])), f"{fr.speed[i]:.0f}"))
        frame = self._renderer.render(xy, heading, length, 1.8, colors)
        title = f"{self.scenario.name}  ({self.config.describe_safety()})"
        return rd.annotate(frame, self._renderer, title=title, time_s=self.sim.time - self._t0, labels=labels)

    def _framed_y_range(self, center: float) -> tuple[float, float]:
        """The y range (m) that shows the lanes around ``center`` below the legend band: at
        the frame's width scale if they fit, else all of them (the view then widens)."""
        from ttc_sumo.viz.render import LEGEND_PX

        w, h = self.render_size
        scale = w / self.render_span  # px per metre if the width sets the scale
        lo, hi = self._renderer.lanes_y_range(center - self.render_span / 2, center + self.render_span / 2)
        lo, hi = round(lo / 4) * 4 - 4.0, round(hi / 4) * 4 + 4.0  # 4 m steps: fewer redraws
        top = hi + (LEGEND_PX + 14) / scale  # room for the legend and the speed labels
        spare = max(0.0, h / scale - (top - lo))  # centre the road in what is left
        return (lo - spare / 2, top + spare / 2)

    def gui_screenshot(self, path: str | Path) -> None:
        """Save sumo-gui's view (its own size) to ``path``; SUMO writes it after the next
        SUMO step (see :meth:`flush_gui`). Nothing without the GUI."""
        self.sim.gui_screenshot(Path(path))

    def flush_gui(self) -> None:
        """Advance SUMO by one step so that a pending screenshot is written (after the
        episode's last decision); nothing without the GUI or once closed."""
        if self.sim.gui and self.sim.running:
            self.sim.step()

    def _output_args(self) -> list[str]:
        if self.sumo_output is None:
            return []
        d = self.sumo_output / f"episode_{self.episode_index}"
        d.mkdir(parents=True, exist_ok=True)
        # fmt: off
        return [
            "--tripinfo-output", str(d / "tripinfo.xml"),
            "--collision-output", str(d / "collisions.xml"),
            "--fcd-output", str(d / "fcd.xml"),
            "--device.ssm.probability", "1",
            "--device.ssm.measures", "TTC DRAC PET",
            "--device.ssm.thresholds", "10 3 2",
            "--device.ssm.range", "100",
            "--device.ssm.file", str(d / "ssm.xml"),
        ]
        # fmt: on

    def _show_interventions(self, replaced: set[str]) -> None:
        """sumo-gui colours at a decision: orange if the layer replaced the action now, magenta
        if it braked the AV during the last decision period, else green again."""
        from ttc_sumo.viz.render import AV_GREEN, BRAKED_MAGENTA, SCS_ORANGE

        for vid in replaced | self._replaced | set(self._braked):
            if vid in self.agents and vid in self._frame.index:  # not crashed or gone since
                self._color(vid, SCS_ORANGE if vid in replaced else BRAKED_MAGENTA if vid in self._braked else AV_GREEN)

    def _color(self, vid: str, rgb: tuple[int, int, int]) -> None:
        self.sim.set_color(vid, (*(int(c) for c in rgb), 255))

    def _follow_in_gui(self) -> None:
        if self._tracked not in self.agents and self.agents:
            self._tracked = self.agents[0]
            self.sim.gui_track(self._tracked)

    def close(self) -> None:
        """Stop SUMO and delete temporary files. Idempotent."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        self.sim.close()
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __reduce__(self) -> tuple:
        """Pickled (e.g. by SuperSuit's or SB3's subprocess vector envs) as its constructor
        arguments: a copy is a new env with its own temporary directory and its own SUMO
        (started at its first ``reset``), never a second handle on this one's."""
        return (_rebuild, (self._init_args, self._init_kwargs))

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass


def _rebuild(args: tuple, kwargs: dict[str, Any]) -> RampMergeEnv:
    return RampMergeEnv(*args, **kwargs)


def _safety_layer(config: EnvConfig, scenario: Scenario) -> SafetyLayer | None:
    """The safety layer object of ``config.safety`` (``sumo`` and ``none`` have none)."""
    if config.scs:
        return SafetyCheck(config.ttc_threshold, config.ttc_horizon, brake=config.scs_brake)
    if config.safety == "shield":
        return Shield(scenario.step_length, scenario.steps_per_decision, barrier_clearance=BARRIER_TOLERANCE)
    return None


def _config(config: EnvConfig | None, options: dict[str, Any], custom_layer: bool) -> EnvConfig:
    """``config`` with the keyword ``options`` on top, validated (errors name the field)."""
    if config is not None and not isinstance(config, EnvConfig):
        raise TypeError(
            f"config must be an EnvConfig, got {type(config).__name__}; pass options as keywords (obs='ttc', ...)"
        )
    base = config.model_dump() if config is not None else {}
    if "scs" in options or "scs_brake" in options:
        base.pop("safety", None)
    if custom_layer:
        if options.get("scs_brake"):
            raise ValueError(
                "scs_brake extends the built-in safety check: use it with scs=True "
                "(a custom safety layer: pass SafetyCheck(brake=True) as safety instead)"
            )
        options = {k: v for k, v in options.items() if k not in ("scs", "scs_brake", "safety")}
        base.pop("safety", None)
    cfg = EnvConfig.model_validate({**base, **options})
    if custom_layer and cfg.av_driver == "sumo":
        raise ValueError("the safety check acts on the policy's actions; it cannot wrap av_driver='sumo'")
    return cfg


def _announce_kernels(config: EnvConfig) -> None:
    """The TTC observation, the SCS and the shield run compiled kernels: say so if they compile now."""
    from ttc_sumo.kernels.cache import announce_first_compilation

    files = []
    if config.obs != "kinematic" or config.scs:  # (the modules are imported only when used)
        from ttc_sumo.kernels import ttc as ttc_kernels

        files.append(ttc_kernels.__file__)
    if config.safety == "shield":
        from ttc_sumo.kernels import failsafe

        files.append(failsafe.__file__)
    if files:
        announce_first_compilation(*files)
