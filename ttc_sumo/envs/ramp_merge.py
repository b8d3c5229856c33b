"""PettingZoo ``ParallelEnv`` of the ramp-merge task on SUMO (one agent per AV)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ttc_sumo.envs.actuation import Actuation
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.envs.decision import Decision, settle
from ttc_sumo.envs.episode import Episode
from ttc_sumo.envs.global_state import ParallelSurface
from ttc_sumo.envs.infos import reset_info
from ttc_sumo.envs.masks import ActionMasks
from ttc_sumo.envs.metrics import EPISODE_METRICS, EpisodeMetrics
from ttc_sumo.envs.outcomes import Outcomes
from ttc_sumo.kernels.cache import announce_first_compilation
from ttc_sumo.observations import OBSERVATIONS, observe_agents
from ttc_sumo.road.geometry import Road
from ttc_sumo.road.lanes import LaneMap
from ttc_sumo.road.scenario import Scenario, load_scenario
from ttc_sumo.road.traffic import write_route_file
from ttc_sumo.safety import LayerContext, SafetyLayer
from ttc_sumo.safety.base import check_agents
from ttc_sumo.safety.supervision import StepSupervision, Violation
from ttc_sumo.safety.v2v import V2VChannel
from ttc_sumo.sim.outputs import episode_output_args
from ttc_sumo.sim.simulation import Backend, SumoSimulation
from ttc_sumo.state.actions import N_ACTIONS, Action, checked_action
from ttc_sumo.state.reader import TrafficReader
from ttc_sumo.state.readings import VehicleReadings
from ttc_sumo.state.snapshot import TrafficSnapshot
from ttc_sumo.viz.gui import GuiView

Obs = dict[str, np.ndarray]
Infos = dict[str, dict[str, Any]]


class RampMergeEnv(ParallelSurface, ParallelEnv[str, np.ndarray, int]):
    """Multi-AV ramp merging on SUMO through libsumo (the full contract: docs/env.md).

    The road: a two-lane main road, an on-ramp joining through an acceleration lane that ends in
    a barrier, then a deceleration lane feeding the off-ramp, every AV's goal (:mod:`ttc_sumo.road.network`).
    Background traffic is SUMO's (Krauss or IDM, LC2013).

    Action Space:
        ``Discrete(5)`` per AV, highway-env's DiscreteMetaAction indices (:mod:`ttc_sumo.state.actions`);
        a missing action counts as IDLE. With ``av_driver="sumo"`` SUMO drives the AVs instead.

    Observation Space:
        That of ``config.obs`` in :data:`~ttc_sumo.observations.OBSERVATIONS` (``kinematic``
        ``Box(-1, 1, (16, 5))``, ``ttc`` ``Box(0, 1, (3, 3, 10))``, ``ttc_goal`` ``Box(0, 1, (97,))``).

    Safety:
        ``config.safety`` names a layer of :data:`~ttc_sumo.safety.SAFETY_LAYERS`. ``info[agent]``
        (one numeric schema at every reset and step, :mod:`~ttc_sumo.envs.infos`): ``scs`` its
        replacement record, ``executed_action``, ``braked_steps`` (SUMO steps a layer braked it).

    Rewards:
        Per AV and decision, the sum of :func:`~ttc_sumo.envs.rewards.reward_terms`, each term in
        ``info[agent]["reward_terms"]``.

    Episode End:
        An AV leaves (terminated) when it arrives, crashes or misses the exit (:mod:`ttc_sumo.envs.outcomes`);
        the others are truncated at the scenario's ``time_limit``. The last step's infos carry
        ``episode_metrics`` (:class:`~ttc_sumo.envs.metrics.EpisodeMetrics`; ``info["episode"]``
        belongs to Gymnasium's ``RecordEpisodeStatistics`` and SB3's ``Monitor``).

    Reset:
        ``reset(seed=s)`` fixes the episode (start and SUMO's seed; ``config.reset="fast"``: see
        :class:`~ttc_sumo.envs.config.EnvConfig`); ``options={"placements": [{"kind": "av", "origin":
        "main", "lane": 0, "pos": 50.0, "speed": 25.0}, ...]}`` gives the start. Infos carry each
        AV's SUMO ``lane`` and road-frame ``position``.

    Args:
        scenario: a :class:`Scenario`, a shipped scenario name or a YAML path.
        config: the :class:`~ttc_sumo.envs.config.EnvConfig`; ``**options``: its fields on top.
        gui: run sumo-gui (needs a display); ``gui_delay``: ms it waits per SUMO step.
        render_mode: ``None``, ``"human"`` (same as ``gui=True``) or ``"rgb_array"``.
        sumo_args: extra SUMO options; ``sumo_output``: a directory for SUMO's tripinfo, fcd,
            collision and ssm outputs of episode k (``sumo_output/episode_<k>/``).
        render_size, render_span: ``rgb_array`` frame size (pixels) and view width (m); ``sumo_backend``:
            ``"auto"`` (libsumo; TraCI for a further env of this process), ``"libsumo"`` or ``"traci"``.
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
        sumo_backend: Backend = "auto",
        **options: Any,
    ) -> None:
        self.config = cfg = EnvConfig.with_options(config, **options)
        view = dict(render_mode=render_mode, render_size=render_size, render_span=render_span, gui_delay=gui_delay)
        io = dict(gui=gui, sumo_args=tuple(sumo_args), sumo_output=sumo_output, sumo_backend=sumo_backend)
        self._init = (scenario, cfg, {**io, **view})
        if render_mode not in (None, "human", "rgb_array"):
            raise ValueError(f"render_mode must be one of ['human', 'rgb_array'] or None, got {render_mode!r}")
        self.render_mode, self.render_size, self.render_span = render_mode, render_size, render_span
        task = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.scenario = sc = cfg.scenario_for(task)
        self._speed_range = np.asarray(sc.reward.speed_range or task.autonomous.target_speeds, dtype=float)  # not cfg's
        layer = cfg.layer
        self.safety: SafetyLayer | None = layer.build(LayerContext(sc.step_length, sc.steps_per_decision, cfg))
        self._observation = OBSERVATIONS.get(cfg.obs)
        announce_first_compilation(*self._observation.kernel_modules, *layer.kernel_modules)
        self.possible_agents = [f"av_{i}" for i in range(sc.n_avs)]
        self.agents: list[str] = []
        self._observation_space = cfg.observation_space()
        self._action_space: spaces.Discrete = spaces.Discrete(N_ACTIONS)
        files = sc.net_files()
        self.lane_map = LaneMap.from_net(files.net, np.asarray(sc.autonomous.target_speeds, dtype=float))
        self._tmp = Path(tempfile.mkdtemp(prefix="ttc_sumo_"))
        routes = write_route_file(sc, self._tmp / "traffic.rou.xml")
        show = gui or render_mode == "human"
        self.sim = SumoSimulation(files.net, [routes], sc.step_length, show, gui_delay, list(sumo_args), sumo_backend)
        self._reader, self._gui = TrafficReader(self.sim, self.lane_map), GuiView(self.sim)
        policy, guarded = cfg.av_driver == "policy", layer.sumo_guarded
        failsafe = self.safety if layer.failsafe else None
        self._actuation = Actuation(self.sim, self.lane_map, sc, policy, guarded, failsafe)  # type: ignore[arg-type]
        self._outcomes = Outcomes(self.sim, self.lane_map, sc, policy and not guarded)
        self._supervision = StepSupervision.of(self.safety, self.sim, self.lane_map)
        self._masks = ActionMasks(self.safety, self.lane_map.road)
        self._v2v = V2VChannel(sc.v2v, layer_models_faults=layer.v2v, layer=cfg.safety)
        self._rgb: Any = None  # the RgbView, made at the first rgb_array render
        self._positions = self._observation.needs_positions or render_mode == "rgb_array"
        self.sumo_output = Path(sumo_output).resolve() if sumo_output is not None else None
        self.episode_index = -1
        self._rng: np.random.Generator | None = None
        self._episode = Episode()
        self._readings = VehicleReadings()
        self._last_obs: Obs = {}  # for state()
        self._snapshot: TrafficSnapshot | None = None
        self._closed = False

    # -- options and spaces ----------------------------------------------------------
    @property
    def road(self) -> Road:
        """The road-frame geometry of the net."""
        return self.lane_map.road

    @property
    def violations(self) -> list[Violation]:
        """The monitor's findings of this episode so far (moment, AV, gap, leader, cause)."""
        return list(self._episode.supervision.violations)

    @property
    def metrics(self) -> EpisodeMetrics:
        """The current episode's metrics so far."""
        return self._episode.metrics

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
        self.episode_index += 1
        sumo_seed = int(self._rng.integers(0, 2**31 - 1))  # drawn in both modes: the same start states
        outputs = episode_output_args(self.sumo_output, self.episode_index)
        self._v2v.start(sumo_seed)
        if self.config.reset == "fast" and self.sim.running and not outputs:
            self.sim.clear()
        else:  # per-episode SUMO output files need a reload
            self.sim.start(seed=sumo_seed, extra_args=outputs)
        starts = self._actuation.starts(self._rng, (options or {}).get("placements"))
        self._episode = self._actuation.insert(starts, self.possible_agents, self.episode_index)
        self.agents = list(self.possible_agents)
        self._gui.start(self.agents)
        self._read()
        if self._supervision is not None:
            self._supervision.start(self._readings)
        infos = {a: reset_info(self._readings.where(a)) for a in self.agents}
        return self._observe(self.agents, infos), infos

    def step(self, actions: dict[str, int]) -> tuple[Obs, dict[str, float], dict[str, bool], dict[str, bool], Infos]:
        """One decision: act (safety layer, actuation, SUMO steps, outcomes), observe, reward, end, info."""
        if not self.agents:
            raise RuntimeError("step() called with no AV left; call reset() first")
        self.sim.check_live()  # before any SUMO call: another env of this process may own SUMO
        decision = self._act(actions)
        ep, truncate = self._episode, self._tick()
        rewards, terms, truncs, infos = settle(
            decision, self.agents, self._readings, ep, self.scenario.reward, self._speed_range, truncate
        )
        obs = self._observe(self.agents, infos)
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        self._gui.follow(self.agents)
        if not self.agents:
            final = ep.metrics.as_dict()
            for a in infos:
                infos[a][EPISODE_METRICS] = final
        return obs, rewards, terms, truncs, infos

    def _act(self, actions: dict[str, int]) -> Decision:
        """The AVs' actions through the safety layer into SUMO, and the decision's SUMO steps."""
        ep = self._episode
        proposed = {a: checked_action(a, actions.get(a, int(Action.IDLE))) for a in self.agents}
        executed, records = self._apply_safety(proposed)
        before = self._readings
        lane_changed, planned_lane = self._actuation.apply(ep, self.agents, executed, before)
        ep.supervision.new_period({a: self._actuation.command(ep, a) for a in self.agents})
        outcome = self._simulate(planned_lane)
        ep.metrics.brakings += len(ep.supervision.braked)
        if self.config.layer.sumo_guarded:  # SUMO changes lanes only when it is safe: count what happened
            lane_changed = {a: c and self._readings.road_lane_changed(before, a) for a, c in lane_changed.items()}
        return Decision(proposed, executed, records, lane_changed, outcome)

    def _tick(self) -> bool:
        """Count the decision; whether the episode reached its time limit."""
        m = self._episode.metrics
        m.steps += 1
        m.sim_time = round(self.sim.time - self._episode.t0, 3)  # SUMO counts whole ms
        return m.sim_time >= self.scenario.time_limit - 1e-9

    def _apply_safety(self, proposed: dict[str, int]) -> tuple[dict[str, int], dict[str, dict[str, Any]]]:
        """The actions to execute and, per AV whose action the safety layer replaced, its record."""
        ep = self._episode
        executed, records = dict(proposed), dict[str, dict[str, Any]]()
        if self.safety is not None:
            snap, index = self.snapshot(), self._readings.index
            executed, records = check_agents(self.safety, snap, self.road, proposed, index, self._v2v)
            ep.metrics.interventions += len(records)
            ep.metrics.fallbacks += sum(1 for r in records.values() if r["kind"] == "fallback")
        live = set(self.agents) & set(self._readings.index)
        self._gui.show_decision(set(records), (ep.replaced, set(ep.supervision.braked)), live)
        ep.replaced = set(records)
        return executed, records

    def _simulate(self, planned_lane: dict[str, int]) -> dict[str, str]:
        """Run the SUMO steps of one decision; the outcome of every AV that left. Reads the new state."""
        ep, out = self._episode, self._outcomes
        outcome: dict[str, str] = {}
        # under SUMO's safety a requested change may not happen: only the lane it is in counts
        planned = {} if self.config.layer.sumo_guarded else planned_lane
        changing = out.reroute_missed(self.agents, self._readings, planned, outcome)
        agents = set(self.agents)
        for k in range(self.scenario.steps_per_decision):
            if self._supervision is not None:
                driving = [a for a in self.agents if a not in outcome]
                now = self.sim.time - ep.t0
                self._gui.braked(self._supervision.step(ep.supervision, driving, ep.params_of, now))
            out.collide(self.sim.step(), agents, outcome, ep)
            if k == 0 and changing:
                out.hand_over(changing, outcome)
        self._read()
        out.conclude(self.agents, self._readings, outcome, ep.metrics)
        return outcome

    # -- state -----------------------------------------------------------------------

    def _read(self) -> None:
        """Read every vehicle once per decision."""
        self._readings = self._reader.read(self._positions)
        self._snapshot = None

    def snapshot(self) -> TrafficSnapshot:
        """The road-frame state of the last decision (built on demand, once per decision;
        empty before the first reset)."""
        if self._snapshot is None:
            ep = self._episode
            self._snapshot = self._reader.snapshot(self._readings, ep.params_of, ep.target)
        return self._snapshot

    def _observe(self, agents: list[str], infos: Infos) -> Obs:  # and the action masks into infos
        r = self._readings
        for a, mask in self._masks.of(agents, r, self.snapshot).items():
            infos[a]["action_mask"] = mask
        o, shape, masks = self._observation, self._observation_space.shape, lambda ego: self._masks.rows(r, ego)
        self._last_obs = observe_agents(o, shape, agents, r, self.snapshot, self.lane_map, self.config, masks)
        return self._last_obs

    def vehicle_states(self) -> dict[str, list]:
        """The vehicles as read at the last decision (for traces, :meth:`VehicleReadings.as_lists`)."""
        return self._readings.as_lists()

    # -- watching --------------------------------------------------------------------

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: a top-down frame ``(H, W, 3)`` uint8 of the last decision that follows
        the AVs (colours: :mod:`ttc_sumo.viz.colours`; each AV's speed above it, the sim time).
        ``"human"``: sumo-gui shows it live; returns None."""
        if self.render_mode != "rgb_array":
            return None
        if self._rgb is None:
            from ttc_sumo.viz.rgb_view import RgbView

            self._rgb = RgbView(self.sim.net, self.render_size, self.render_span)
        ep = self._episode
        title = f"{self.scenario.name}  ({self.config.describe_safety()})"
        marks = (ep.replaced, ep.supervision.braked)
        time_s = self.sim.time - ep.t0
        return self._rgb.frame(self._readings, ep.params_of, self.agents, marks, title, time_s, self.lane_map.end_s)

    def gui_screenshot(self, path: str | Path) -> None:
        """Save sumo-gui's view to ``path`` after the next SUMO step (:meth:`flush_gui`); nothing without the GUI."""
        self.sim.gui_screenshot(Path(path))

    def flush_gui(self) -> None:
        """Advance SUMO by one step so that a pending screenshot is written (after the
        episode's last decision); nothing without the GUI or once closed."""
        if self.sim.gui and self.sim.running:
            self.sim.step()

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
        return (_rebuild, self._init)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass


def _rebuild(scenario: Scenario | str | Path, config: EnvConfig, kwargs: dict[str, Any]) -> RampMergeEnv:
    return RampMergeEnv(scenario, config, **kwargs)
