"""Hand-built road-frame snapshots for the pure TTC/SCS tests."""

from __future__ import annotations

import numpy as np

from ttc_sumo.state.snapshot import TrafficSnapshot


def make_snapshot(*vehicles: dict) -> TrafficSnapshot:
    """Vehicles as dicts (s, lane, speed, optional av/static/ti/length); defaults:
    length 5, accel 3, decel 5, max_speed 35, target index 1 for AVs."""

    def col(key, default, dtype=float):
        return np.array([v.get(key, default) for v in vehicles], dtype=dtype)

    av = col("av", False, bool)
    return TrafficSnapshot(
        ids=tuple(f"v{i}" for i in range(len(vehicles))),
        s=col("s", 0.0),
        lane=col("lane", 1, np.int64),
        speed=col("speed", 0.0),
        length=col("length", 5.0),
        accel=col("accel", 3.0),
        decel=col("decel", 5.0),
        max_speed=col("max_speed", 35.0),
        is_av=av,
        is_static=col("static", False, bool),
        target_index=np.where(av, col("ti", 1, np.int64), -1),
    )
