"""Infos any buffer can hold: one numeric schema at every reset and step (docs/env.md#infos)."""

from __future__ import annotations

import numpy as np
import pytest

from ttc_sumo.envs.infos import NOT_REPLACED, OUTCOMES, SCS_KINDS, reset_info, scs_info, scs_record
from ttc_sumo.envs.metrics import EPISODE_METRICS


def _flat(info: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for k, v in info.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_the_safety_record_round_trips_and_keeps_its_fields():
    rec = {"proposed": 3, "chosen": 1, "ttc_before": 0.8, "ttc_after": float("inf"), "kind": "fallback"}
    info = scs_info(rec)
    assert set(info) == set(NOT_REPLACED) == set(scs_info(None))
    assert info["replaced"] == 1 and SCS_KINDS[info["kind"]] == "fallback"
    assert scs_record(info) == {**rec, "ttc_after": None}  # as traces keep it
    assert scs_record(scs_info(None)) is None
    assert OUTCOMES.index("driving") == 0 and set(reset_info({"lane": 1})) >= {"outcome", "scs", "reward_terms"}


@pytest.mark.sumo
@pytest.mark.parametrize("safety", ["shield", "scs"])
def test_a_whole_episodes_infos_stack_into_numeric_arrays(make_env, safety):
    env = make_env("hard", obs="ttc", safety=safety)
    rng = np.random.default_rng(1)
    rows: list[dict[str, object]] = []
    for seed in (0, 1):
        _, infos = env.reset(seed=seed)
        rows += [_flat(i) for i in infos.values()]
        while env.agents:
            _, _, _, _, infos = env.step({a: int(rng.integers(5)) for a in env.agents})
            rows += [_flat({k: v for k, v in i.items() if k != EPISODE_METRICS}) for i in infos.values()]
            ends = [i[EPISODE_METRICS] for i in infos.values() if EPISODE_METRICS in i]
            assert all(np.asarray(list(m.values())).dtype.kind in "iuf" for m in ends)
    keys = set(rows[0])
    assert all(set(r) == keys for r in rows), "one schema at every reset and step"
    for k in sorted(keys):
        column = np.asarray([r[k] for r in rows])
        assert column.dtype.kind in "iuf", (k, column.dtype)  # no None, no string
        assert not np.isnan(column.astype(float)).any(), k
    outcomes = {OUTCOMES[int(o)] for o in np.asarray([r["outcome"] for r in rows])}
    assert "driving" in outcomes and outcomes - {"driving"}  # AVs left
    if safety == "scs":
        assert np.asarray([r["scs.replaced"] for r in rows]).any()  # records in the same fields
