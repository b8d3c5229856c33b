"""The per-AV ``info`` of every ``reset`` and ``step``: one fixed schema, numbers only, so any
buffer can stack a whole episode's infos (Tianshou, skrl, AgileRL; TorchRL, which wants flat keys
only, through :class:`~ttc_sumo.envs.flat_infos.FlatInfos`).

``info[agent]`` (docs/env.md#infos):

- ``outcome``: an index of :data:`OUTCOMES` (0 driving, 1 arrived, 2 crashed, 3 missed, 4 timeout);
- ``lane``: the road-frame lane (``road_lane`` of :mod:`ttc_sumo.state.snapshot`), ``position`` the
  road-frame position (m), ``on_road`` 1/0: -1 and -1.0 with ``on_road`` 0 once the AV has left SUMO;
- ``proposed_action``, ``executed_action``: the decision's actions (-1 at reset);
- ``scs``: the safety layer's record, the same fields every step: ``replaced`` 1/0, ``kind`` an
  index of :data:`SCS_KINDS` (0 none, 1 replaced, 2 fallback), ``proposed``, ``chosen`` (-1 if
  kept), ``ttc_before``, ``ttc_after`` (s; -1.0 if kept, ``inf`` for no conflict);
- ``braked_steps``, ``invariant_violations``: counts of the decision period;
- ``action_mask``: ``int8`` per action, 1 where the layer would keep it (:mod:`~ttc_sumo.envs.masks`);
- ``reward_terms``: the reward's terms (zeros at reset).

The last step's infos add ``episode_metrics`` (the episode's numbers). SUMO's lane ids are in
:meth:`~ttc_sumo.envs.ramp_merge.RampMergeEnv.vehicle_states` and traces, not in infos.
"""

from __future__ import annotations

import math
from typing import Any

OUTCOMES = ("driving", "arrived", "crashed", "missed", "timeout")
SCS_KINDS = ("none", "replaced", "fallback")
REWARD_TERMS = ("collision", "arrival", "speed", "lane_change", "missed", "intervention")
NOT_REPLACED: dict[str, float | int] = {
    "replaced": 0,
    "kind": 0,
    "proposed": -1,
    "chosen": -1,
    "ttc_before": -1.0,
    "ttc_after": -1.0,
}


def scs_info(record: dict[str, Any] | None) -> dict[str, float | int]:
    """A safety layer's replacement record (or none) in the fixed numeric form."""
    if not record:
        return dict(NOT_REPLACED)
    return {
        "replaced": 1,
        "kind": SCS_KINDS.index(record.get("kind", "replaced")),
        "proposed": int(record["proposed"]),
        "chosen": int(record["chosen"]),
        "ttc_before": float(record["ttc_before"]),
        "ttc_after": float(record["ttc_after"]),
    }


def scs_record(info: dict[str, float | int]) -> dict[str, Any] | None:
    """The record as traces keep it (``kind`` by name, an infinite TTC as ``None``); None if kept."""
    if not info.get("replaced"):
        return None

    def ttc(v: float | int) -> float | None:
        return None if not math.isfinite(v) else float(v)

    return {
        "proposed": int(info["proposed"]),
        "chosen": int(info["chosen"]),
        "ttc_before": ttc(info["ttc_before"]),
        "ttc_after": ttc(info["ttc_after"]),
        "kind": SCS_KINDS[int(info["kind"])],
    }


def reset_info(where: dict[str, float | int]) -> dict[str, Any]:
    """An AV's info at reset: the step schema with nothing decided yet."""
    return {
        "reward_terms": dict.fromkeys(REWARD_TERMS, 0.0),
        "proposed_action": -1,
        "executed_action": -1,
        "scs": dict(NOT_REPLACED),
        "braked_steps": 0,
        "invariant_violations": 0,
        "outcome": 0,
        **where,
    }
