"""Episode recordings: what happened at every decision, and re-running it exactly.

Format ``ttc-sumo-trace/2``: JSON Lines, one object per line.

* line 1, the header: ``{"format", "scenario": <full scenario>, "env": <EnvConfig>, "seed",
  "policy", "versions"}`` (``env`` is :class:`~ttc_sumo.envs.config.EnvConfig` as JSON: obs,
  av_driver, safety, ttc_threshold, ttc_horizon, ttc_bin_width);
* ``{"decision": k, "time": s, "vehicles": {...}, "proposed": {...}, "executed": {...},
  "scs": {agent: record}, "braked": {agent: steps}, "rewards": {...}, "outcomes": {...}}``
  (and ``"violations": [{time, av, gap, leader, cause}]`` where the shield's monitor found any)
  per decision, where ``scs`` has the safety layer's record of each AV whose action it
  replaced at the decision (proposed, chosen, ttc_before, ttc_after, kind: ``replaced`` or
  ``fallback``; an infinite TTC is ``null``), ``braked`` the SUMO steps in which it braked
  an AV between decisions (AVs it did not brake are left out), and
  ``vehicles`` is the state *before* the decision: ``ids``, SUMO ``lane``, lane ``pos``
  (m, front bumper), ``speed`` (m/s) and road-frame ``s`` (m), rounded to 1e-6;
* last line ``{"episode": <metrics>}``.

Format ``ttc-sumo-trace/1`` (before :class:`EnvConfig`) is read too: its header's ``env``
had the flat ``scs`` / ``scs_brake`` booleans, which :mod:`ttc_sumo.envs.migrations` maps to ``safety``.

Replaying resets the same env with the same seed and feeds the recorded *proposed*
actions (the safety layer decides again, deterministically), comparing every decision's
vehicles, executed actions and rewards with the recording. A custom ``SafetyLayer`` is
not recorded: replay uses the header's ``safety`` as written.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.envs.infos import OUTCOMES, scs_record

if TYPE_CHECKING:
    from ttc_sumo.envs.ramp_merge import RampMergeEnv

FORMAT = "ttc-sumo-trace/2"
READABLE_FORMATS = ("ttc-sumo-trace/1", FORMAT)


class TraceWriter:
    """Writes one episode's trace as it happens."""

    def __init__(self, path: str | Path, env: RampMergeEnv, seed: int, policy: str) -> None:
        from ttc_sumo.version import __version__

        if env.config.reset == "fast" and env.episode_index > 0:
            raise ValueError(
                "a trace is re-run alone from its seed, which reset='fast' reproduces only for an env's "
                "first episode: record traces with reset='reload'"
            )
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f: TextIO = self.path.open("w")
        self._k = 0
        self._violations = 0
        self._write(
            {
                "format": FORMAT,
                "scenario": env.scenario.model_dump(mode="json"),
                "env": env.config.model_dump(mode="json"),
                "seed": seed,
                "policy": policy,
                "versions": {"ttc_sumo": __version__, "sumo": _sumo_version()},
            }
        )

    def _write(self, obj: dict) -> None:
        self._f.write(json.dumps(obj, separators=(",", ":")) + "\n")

    def decision(self, env: RampMergeEnv, vehicles: dict, actions: dict[str, int], rewards: dict, infos: dict) -> None:
        self._write(
            {
                "decision": self._k,
                "time": round(env.metrics.sim_time, 6),
                "vehicles": vehicles,
                "proposed": {a: int(x) for a, x in sorted(actions.items())},
                "executed": {a: infos[a]["executed_action"] for a in sorted(infos)},
                "scs": scs_records(infos),
                "braked": braked_steps(infos),
                "rewards": {a: round(float(r), 9) for a, r in sorted(rewards.items())},
                "outcomes": {a: OUTCOMES[int(infos[a]["outcome"])] for a in sorted(infos)},
                **self._new_violations(env),
            }
        )
        self._k += 1

    def _new_violations(self, env: RampMergeEnv) -> dict[str, list[dict]]:
        """The monitor's violations since the last decision (none: no key)."""
        found = env.violations[self._violations :]
        self._violations += len(found)
        return {"violations": [v.as_dict() for v in found]} if found else {}

    def close(self, metrics: dict | None) -> None:
        if metrics is not None:
            self._write({"episode": metrics})
        self._f.close()


def scs_records(infos: dict) -> dict[str, dict]:
    """The SCS records of a step's infos as plain JSON (an infinite TTC is ``null``)."""
    out = {}
    for a in sorted(infos):
        rec = scs_record(infos[a]["scs"])
        if rec is not None:
            out[a] = rec
    return out


def braked_steps(infos: dict) -> dict[str, int]:
    """SUMO steps each AV of a step's infos was braked between decisions (only those braked)."""
    return {a: int(infos[a]["braked_steps"]) for a in sorted(infos) if infos[a].get("braked_steps", 0)}


def _sumo_version() -> str:
    try:
        from importlib.metadata import version

        return version("eclipse-sumo")
    except Exception:
        return "unknown"


@dataclass
class Trace:
    """A parsed recording: its header, decisions and final metrics."""

    header: dict[str, Any]
    decisions: list[dict[str, Any]] = field(default_factory=list)
    episode: dict[str, Any] | None = None

    @property
    def config(self) -> EnvConfig:
        """The env options it was recorded with."""
        return EnvConfig.from_saved(self.header["env"])


def read_trace(path: str | Path) -> Trace:
    """Parse a trace file; a file of another format is a ValueError naming it."""
    path = Path(path)
    lines = path.read_text().splitlines()
    try:
        objs = [json.loads(line) for line in lines if line.strip()]
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not a ttc-sumo trace (bad JSON line: {exc})") from None
    if not objs or objs[0].get("format") not in READABLE_FORMATS:
        raise ValueError(f"{path}: not a {FORMAT} file")
    trace = Trace(objs[0])
    for o in objs[1:]:
        if "decision" in o:
            trace.decisions.append(o)
        elif "episode" in o:
            trace.episode = o["episode"]
    return trace


def compare_decision(recorded: dict, vehicles: dict, infos: dict, rewards: dict) -> str | None:
    """The first difference between a recorded decision and a replayed one, or None."""
    diff = (
        _vehicles_diff(recorded["vehicles"], vehicles)
        or _executed_diff(recorded, infos)
        or _scs_diff(recorded, infos)
        or _braked_diff(recorded, infos)
        or _rewards_diff(recorded, rewards)
    )
    return None if diff is None else f"decision {recorded['decision']}: {diff}"


def _vehicles_diff(recorded: dict, vehicles: dict) -> str | None:
    if recorded != vehicles:
        for key in ("ids", "lane", "pos", "speed", "s"):
            if recorded[key] != vehicles[key]:
                return f"vehicle {key} differ: recorded {recorded[key]} vs {vehicles[key]}"
    return None


def _executed_diff(recorded: dict, infos: dict) -> str | None:
    executed = {a: infos[a]["executed_action"] for a in sorted(infos)}
    if recorded["executed"] != executed:
        return f"executed actions differ: recorded {recorded['executed']} vs {executed}"
    return None


def _scs_diff(recorded: dict, infos: dict) -> str | None:
    scs = scs_records(infos)
    if any("kind" not in r for r in recorded["scs"].values()):  # ttc-sumo-trace/1 records had no kind
        scs = {a: {f: v for f, v in r.items() if f != "kind"} for a, r in scs.items()}
    if recorded["scs"] != scs:
        return f"safety-check records differ: recorded {recorded['scs']} vs {scs}"
    return None


def _braked_diff(recorded: dict, infos: dict) -> str | None:
    braked = braked_steps(infos)
    if recorded.get("braked", braked) != braked:
        return f"braking between decisions differs: recorded {recorded['braked']} vs {braked}"
    return None


def _rewards_diff(recorded: dict, rewards: dict) -> str | None:
    got = {a: round(float(r), 9) for a, r in sorted(rewards.items())}
    if recorded["rewards"] != got:
        return f"rewards differ: recorded {recorded['rewards']} vs {got}"
    return None
