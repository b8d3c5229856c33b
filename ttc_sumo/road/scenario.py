"""Typed, validated scenario files (``scenarios/*.yaml``).

A scenario fixes the road, the traffic, the timing, the AVs' speed set and the reward
weights. Unknown keys, wrong types and impossible values are rejected with an error
naming the field (pydantic does the type checking; cross-field checks are below).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, NonNegativeInt, PositiveFloat, ValidationError, model_validator

from ttc_sumo.road.data import shipped_dir
from ttc_sumo.road.network import NetworkFiles, RampGeometry, ensure_ramp_net


class ScenarioError(ValueError):
    """A scenario file or value is invalid; the message names the file and field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Origins(_Strict):
    """How many vehicles start on the main road (both lanes) and on the on-ramp."""

    main: NonNegativeInt = 0
    ramp: NonNegativeInt = 0

    @property
    def total(self) -> int:
        return self.main + self.ramp


class VehicleSpec(_Strict):
    """Physical parameters of a vehicle class (SUMO vType attributes)."""

    length: PositiveFloat = 5.0
    min_gap: float = Field(2.5, ge=0.0)
    accel: PositiveFloat = 2.6
    decel: PositiveFloat = 4.5
    emergency_decel: PositiveFloat = 9.0
    max_speed: PositiveFloat = 40.0


class LaneChangeSpec(_Strict):
    """LC2013 attributes of the background drivers; a field left out keeps SUMO's default
    (and is not written, so the route file is the same as without it).

    ``cooperative`` (``lcCooperative``, SUMO default 1): willingness to change lanes to let a
    blocked car in; ``cooperative_speed`` (``lcCooperativeSpeed``, default ``cooperative``):
    how much it slows down or speeds up to open a gap for one; ``assertive``
    (``lcAssertive``, default 1): above 1 it accepts gaps that much smaller (SUMO divides
    the follower's secure gap by it); ``speed_gain`` (``lcSpeedGain``, default 1) and
    ``keep_right`` (``lcKeepRight``, default 1): eagerness to overtake and to return right.
    """

    cooperative: float | None = Field(None, ge=0.0, le=1.0)
    cooperative_speed: float | None = Field(None, ge=0.0, le=1.0)
    assertive: PositiveFloat | None = None
    speed_gain: float | None = Field(None, ge=0.0)
    keep_right: float | None = Field(None, ge=0.0)

    def sumo_attributes(self) -> dict[str, str]:
        """The given fields as vType attributes (``lcCooperative="0"`` ...)."""
        names = {
            "cooperative": "lcCooperative",
            "cooperative_speed": "lcCooperativeSpeed",
            "assertive": "lcAssertive",
            "speed_gain": "lcSpeedGain",
            "keep_right": "lcKeepRight",
        }
        return {attr: f"{value}" for name, attr in names.items() if (value := getattr(self, name)) is not None}


class EnvironmentalTraffic(Origins):
    """Background vehicles driven by SUMO.

    ``model`` picks the car-following/lane-change pair: ``krauss`` (SUMO's default
    Krauss + LC2013) or ``idm`` (IDM + LC2013, the closest SUMO pair to the paper's
    IDM/MOBIL). ``sigma`` is the driver imperfection (Krauss dawdling, IDM noise).
    ``lane_change``: the drivers' LC2013 parameters (:class:`LaneChangeSpec`).
    """

    model: Literal["krauss", "idm"] = "krauss"
    sigma: float = Field(0.5, ge=0.0, le=1.0)
    speed_factor: PositiveFloat = Field(1.0, description="desired speed / speed limit")
    vehicle: VehicleSpec = VehicleSpec()
    lane_change: LaneChangeSpec = LaneChangeSpec()


class AutonomousVehicles(Origins):
    """AVs: driven by the policy with SUMO's safety off, all bound for the off-ramp.

    ``target_speeds`` are the speeds FASTER/SLOWER step between (highway-env's
    DiscreteMetaAction uses 20/25/30 m/s); an AV reaches a new target at its
    ``vehicle.accel`` / ``vehicle.decel``.
    """

    target_speeds: tuple[PositiveFloat, ...] = (20.0, 25.0, 30.0)
    vehicle: VehicleSpec = VehicleSpec()

    @model_validator(mode="after")
    def _sorted_speeds(self) -> AutonomousVehicles:
        ts = self.target_speeds
        if len(ts) < 1 or list(ts) != sorted(set(ts)):
            raise ValueError(f"target_speeds must be strictly increasing, got {list(ts)}")
        if ts[-1] > self.vehicle.max_speed:
            raise ValueError(f"target speed {ts[-1]} exceeds vehicle.max_speed {self.vehicle.max_speed}")
        return self


class Obstacle(_Strict):
    """A static obstacle (a stopped vehicle) on the ``main`` edge between the lanes."""

    lane: Literal[0, 1] = Field(description="main-road lane index (0 right, 1 left)")
    position: float = Field(ge=0.0, description="front bumper, metres from the start of edge 'main'")
    length: PositiveFloat = 5.0


class Spawn(_Strict):
    """Where and how fast vehicles start.

    Vehicles start at uniformly random, non-overlapping positions: on the two lanes of
    ``upstream`` (main) and on ``onramp`` (ramp), within ``[margin, length - margin]``,
    front bumpers at least ``min_spacing`` apart in a lane.
    """

    min_spacing: PositiveFloat = Field(15.0, description="front-to-front, m")
    margin: float = Field(10.0, ge=0.0, description="kept free at both ends of a start edge")
    main_speed: float = Field(25.0, ge=0.0)
    ramp_speed: float = Field(20.0, ge=0.0)


class RewardWeights(_Strict):
    """Weights of the paper's reward terms (Eq. 3), per AV and decision.

    * ``collision`` (r_c): once, when the AV is involved in a collision or hits the barrier.
    * ``arrival`` (r_a): once, when the AV enters the off-ramp.
    * ``speed`` (r_s): every decision, times the AV's speed scaled to [0, 1] between the
      lowest and highest target speed of the task (clipped): rewards driving fast.
      ``speed_range`` (m/s, low and high) replaces that scale, e.g. to reward speeds above the
      task's top target for AVs given faster targets (not in the paper; default: the task's).
    * ``lane_change`` (r_l): every executed lane change (a penalty, so <= 0).
    * ``missed``: once, when the AV passes the exit in a main lane (not in the paper; 0).
    * ``intervention``: every decision at which the safety layer replaced the AV's action (not
      in the paper; 0). Krasowski et al. (*Provably safe RL*) found such a penalty helps a
      shielded learner; with it the policy learns to propose what the layer keeps.

    Defaults: the paper's Table 2 values are not in its text. We keep highway-env's
    proportions (collision -1, high speed 0.4, lane change 0, arrival 1 in its merge/exit
    envs) scaled so that one arrival outweighs a whole episode of speed reward: an episode
    has ~40 decisions, so 0.1 * 40 = 4 < 10.
    """

    collision: float = Field(-10.0, le=0.0)
    arrival: float = Field(10.0, ge=0.0)
    speed: float = Field(0.1, ge=0.0)
    lane_change: float = Field(-0.05, le=0.0)
    missed: float = Field(0.0, le=0.0)
    intervention: float = Field(0.0, le=0.0)
    speed_range: tuple[PositiveFloat, PositiveFloat] | None = None

    @model_validator(mode="after")
    def _increasing_range(self) -> RewardWeights:
        if self.speed_range is not None and not self.speed_range[0] < self.speed_range[1]:
            raise ValueError(f"reward.speed_range must be (low, high) with low < high, got {list(self.speed_range)}")
        return self


class V2V(_Strict):
    """The AVs' V2V channel, over which the safety layers broadcast their plans.

    Every decision, the message of each AV to each other AV is lost with probability ``loss``
    (independently, seeded by the episode) and arrives ``delay`` decisions late: with a delay, a
    receiver has the sender's plan of ``delay`` decisions ago, never its current one. Defaults:
    a perfect channel (the paper's assumption).
    """

    loss: float = Field(0.0, ge=0.0, le=1.0, description="probability that a message is lost")
    delay: NonNegativeInt = Field(0, description="decisions a message takes to arrive")


class Scenario(_Strict):
    """A ramp-merge scenario."""

    name: str
    description: str = ""
    network: RampGeometry = RampGeometry()
    v2v: V2V = V2V()
    net_file: Path | None = Field(None, description="optional prebuilt net; relative to the scenario file")
    autonomous: AutonomousVehicles
    environmental: EnvironmentalTraffic = EnvironmentalTraffic()
    obstacles: tuple[Obstacle, ...] = ()
    spawn: Spawn = Spawn()
    reward: RewardWeights = RewardWeights()
    time_limit: PositiveFloat = Field(80.0, description="episode length, s (truncation)")
    step_length: PositiveFloat = Field(0.1, le=1.0, description="SUMO step, s")
    decision_period: PositiveFloat = Field(1.0, description="s between AV decisions")

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        if self.autonomous.total < 1:
            raise ValueError("autonomous: at least one AV is needed (main + ramp >= 1)")
        ratio = self.decision_period / self.step_length
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"decision_period ({self.decision_period}) must be a multiple of step_length ({self.step_length})"
            )
        g = self.network
        sp = self.spawn
        for where, length, lanes in (("main", g.upstream_length, 2), ("ramp", g.ramp_length, 1)):
            n = getattr(self.autonomous, where) + getattr(self.environmental, where)
            cap = lanes * lane_capacity(length, sp.margin, sp.min_spacing)
            if n > cap:
                raise ValueError(
                    f"{n} vehicles start on the {where} road but at most {cap} fit "
                    f"(length {length} m, spawn.margin {sp.margin} m, spawn.min_spacing {sp.min_spacing} m)"
                )
        veh = max(self.autonomous.vehicle.length, self.environmental.vehicle.length)
        if sp.min_spacing < veh:
            raise ValueError(f"spawn.min_spacing ({sp.min_spacing}) is shorter than a vehicle ({veh} m)")
        for i, ob in enumerate(self.obstacles):
            if not ob.length <= ob.position <= g.main_length:
                raise ValueError(
                    f"obstacles[{i}].position {ob.position} must lie in [{ob.length}, {g.main_length}] (edge 'main')"
                )
        return self

    @property
    def steps_per_decision(self) -> int:
        return int(round(self.decision_period / self.step_length))

    @property
    def n_avs(self) -> int:
        return self.autonomous.total

    def net_files(self) -> NetworkFiles:
        """The scenario's own ``net_file``, or the (committed or cached) net of its geometry."""
        if self.net_file is not None:
            return NetworkFiles(self.net_file.parent, self.net_file)
        return ensure_ramp_net(self.network)


def lane_capacity(length: float, margin: float, spacing: float) -> int:
    """How many vehicles fit in one start lane."""
    usable = length - 2 * margin
    return 0 if usable < 0 else int(math.floor(usable / spacing)) + 1


def format_validation_error(exc: ValidationError) -> str:
    """A pydantic validation error as one line: ``field: message; ...``."""
    parts = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"])
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown field"
        elif err["type"] == "value_error" and "error" in err.get("ctx", {}):
            msg = str(err["ctx"]["error"])
        parts.append(f"{loc}: {msg}" if loc else msg)
    return "; ".join(parts)


def scenario_from_dict(data: object, source: str = "<dict>", base_dir: Path | None = None) -> Scenario:
    """Validate ``data`` into a :class:`Scenario`; ``net_file`` is resolved against ``base_dir``."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a mapping, got {type(data).__name__}")
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(f"{source}: {format_validation_error(exc)}") from None
    if sc.net_file is not None:
        net = sc.net_file if sc.net_file.is_absolute() else (base_dir or Path.cwd()) / sc.net_file
        if not net.exists():
            raise ScenarioError(f"{source}: net_file: file not found: {net}")
        sc = sc.model_copy(update={"net_file": net.resolve()})
    return sc


def shipped_scenarios() -> dict[str, Path]:
    """Names and paths of the scenarios shipped in ``scenarios/``."""
    root = shipped_dir("scenarios")
    return {p.stem: p for p in sorted(root.glob("*.yaml"))}


def _one_line(exc: yaml.YAMLError) -> str:
    """A PyYAML error as one line: what is wrong and where (``line L, column C``)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    context = getattr(exc, "context", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"{problem}{where}" + (f" ({context})" if context else "")


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, except that a key given twice in a mapping is an error (PyYAML
    keeps the last one silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name (``simple``, ``hard``, ...) or a YAML file by path."""
    shipped = shipped_scenarios()
    key = str(name_or_path)
    if key in shipped:
        path = shipped[key]
    else:
        path = Path(name_or_path)
        if not path.exists():
            raise ScenarioError(
                f"scenario '{key}' is neither a shipped scenario ({', '.join(shipped)}) nor an existing file"
            )
        if path.is_dir():
            raise ScenarioError(f"scenario '{key}' is a directory; give a scenario YAML file")
    try:
        data = yaml.load(path.read_text(), Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML: {_one_line(exc)}") from None
    return scenario_from_dict(data, source=str(path), base_dir=path.parent)
