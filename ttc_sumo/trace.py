"""Episode recordings: what happened at every decision, and re-running it exactly.

Format ``ttc-sumo-trace/1``: JSON Lines, one object per line.

* line 1, the header: ``{"format", "scenario": <full scenario>, "env": {obs, av_driver,
  scs, ttc_threshold, scs_brake, ttc_horizon, ttc_bin_width}, "seed", "policy", "versions"}``;
* ``{"decision": k, "time": s, "vehicles": {...}, "proposed": {...}, "executed": {...},
  "scs": {agent: record}, "rewards": {...}, "outcomes": {...}}`` per decision (an
  infinite TTC in an SCS record is ``null``), where
  ``vehicles`` is the state *before* the decision: ``ids``, SUMO ``lane``, lane ``pos``
  (m, front bumper), ``speed`` (m/s) and road-frame ``s`` (m), rounded to 1e-6;
* last line ``{"episode": <metrics>}``.

Replaying resets the same env with the same seed and feeds the recorded *proposed*
actions (the safety check decides again, deterministically), comparing every decision's
vehicles, executed actions and rewards with the recording. A custom ``SafetyLayer`` is
not recorded: replay uses ``scs``/``ttc_threshold`` as written.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

FORMAT = "ttc-sumo-trace/1"


def env_header(env) -> dict[str, Any]:
    """What it takes to rebuild ``env`` (a :class:`~ttc_sumo.env.RampMergeEnv`)."""
    from ttc_sumo.scs import SafetyCheck

    safety = env.safety
    return {
        "obs": env.obs_type,
        "av_driver": env.av_driver,
        "scs": safety is not None,
        "ttc_threshold": safety.threshold if isinstance(safety, SafetyCheck) else 3.0,
        "scs_brake": safety.brake if isinstance(safety, SafetyCheck) else False,
        "ttc_horizon": env.ttc_horizon,
        "ttc_bin_width": env.ttc_bin_width,
    }


class TraceWriter:
    """Writes one episode's trace as it happens."""

    def __init__(self, path: str | Path, env, seed: int, policy: str) -> None:
        import libsumo  # noqa: F401  (version below)

        from ttc_sumo import __version__

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f: TextIO = self.path.open("w")
        self._k = 0
        self._write(
            {
                "format": FORMAT,
                "scenario": env.scenario.model_dump(mode="json"),
                "env": env_header(env),
                "seed": seed,
                "policy": policy,
                "versions": {"ttc_sumo": __version__, "sumo": _sumo_version()},
            }
        )

    def _write(self, obj: dict) -> None:
        self._f.write(json.dumps(obj, separators=(",", ":")) + "\n")

    def decision(self, env, vehicles: dict, actions: dict[str, int], rewards: dict, infos: dict) -> None:
        self._write(
            {
                "decision": self._k,
                "time": round(env.metrics.sim_time, 6),
                "vehicles": vehicles,
                "proposed": {a: int(x) for a, x in sorted(actions.items())},
                "executed": {a: infos[a]["executed_action"] for a in sorted(infos)},
                "scs": scs_records(infos),
                "rewards": {a: round(float(r), 9) for a, r in sorted(rewards.items())},
                "outcomes": {a: infos[a]["outcome"] for a in sorted(infos)},
            }
        )
        self._k += 1

    def close(self, metrics: dict | None) -> None:
        if metrics is not None:
            self._write({"episode": metrics})
        self._f.close()


def scs_records(infos: dict) -> dict[str, dict]:
    """The SCS records of a step's infos as plain JSON (an infinite TTC is ``null``)."""
    out = {}
    for a in sorted(infos):
        rec = infos[a].get("scs")
        if rec:
            out[a] = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in rec.items()}
    return out


def _sumo_version() -> str:
    try:
        from importlib.metadata import version

        return version("eclipse-sumo")
    except Exception:
        return "unknown"


@dataclass
class Trace:
    header: dict[str, Any]
    decisions: list[dict[str, Any]] = field(default_factory=list)
    episode: dict[str, Any] | None = None


def read_trace(path: str | Path) -> Trace:
    """Parse a trace file; a file of another format is a ValueError naming it."""
    path = Path(path)
    lines = path.read_text().splitlines()
    try:
        objs = [json.loads(line) for line in lines if line.strip()]
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not a ttc-sumo trace (bad JSON line: {exc})") from None
    if not objs or objs[0].get("format") != FORMAT:
        raise ValueError(f"{path}: not a {FORMAT} file")
    trace = Trace(objs[0])
    for o in objs[1:]:
        if "decision" in o:
            trace.decisions.append(o)
        elif "episode" in o:
            trace.episode = o["episode"]
    return trace


class TracePolicy:
    """Plays back the proposed actions of a trace."""

    name = "trace"

    def __init__(self, trace: Trace) -> None:
        self.trace = trace
        self.av_driver = trace.header["env"]["av_driver"]
        self._k = 0

    def reset(self, seed: int | None) -> None:
        self._k = 0

    def act(self, observations: dict) -> dict[str, int]:
        if self._k >= len(self.trace.decisions):
            raise ValueError(f"the trace has only {len(self.trace.decisions)} decisions but the episode goes on")
        actions = self.trace.decisions[self._k]["proposed"]
        self._k += 1
        return dict(actions)


def compare_decision(recorded: dict, vehicles: dict, infos: dict, rewards: dict) -> str | None:
    """The first difference between a recorded decision and a replayed one, or None."""
    k = recorded["decision"]
    if recorded["vehicles"] != vehicles:
        for key in ("ids", "lane", "pos", "speed", "s"):
            if recorded["vehicles"][key] != vehicles[key]:
                return f"decision {k}: vehicle {key} differ: recorded {recorded['vehicles'][key]} vs {vehicles[key]}"
    executed = {a: infos[a]["executed_action"] for a in sorted(infos)}
    if recorded["executed"] != executed:
        return f"decision {k}: executed actions differ: recorded {recorded['executed']} vs {executed}"
    scs = scs_records(infos)
    if recorded["scs"] != scs:
        return f"decision {k}: safety-check records differ: recorded {recorded['scs']} vs {scs}"
    got = {a: round(float(r), 9) for a, r in sorted(rewards.items())}
    if recorded["rewards"] != got:
        return f"decision {k}: rewards differ: recorded {recorded['rewards']} vs {got}"
    return None
