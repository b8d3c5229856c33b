"""The paper's baseline kinematic observation (highway-env's ``Kinematics``), pure numpy.

Each AV sees a ``(rows, 5)`` array of ``(presence, x, y, vx, vy)``:

* row 0 is the AV itself: ``x`` = its road-frame position / road length (where it is on
  the way to the exit), ``y`` = its Cartesian y / ``y_range``, ``vx, vy`` / ``v_range``;
* rows 1.. are the nearest other vehicles (by Euclidean distance, at most ``x_range``
  away, nearest first) relative to the AV: ``dx / x_range``, ``dy / y_range``,
  ``dvx / v_range``, ``dvy / v_range``; unused rows are all zero (presence 0).

Values are clipped to [-1, 1]. Lane changes in SUMO are instantaneous, so ``vy`` only
reflects driving on the angled ramps.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ttc_sumo.observations.base import OBSERVATIONS, ObservationInput, ObservationSettings

FEATURES = ("presence", "x", "y", "vx", "vy")
#: Rows of the observation: the AV itself and its 15 nearest vehicles (the paper's 16 x 5).
ROWS = 16


def observation_space(rows: int = ROWS) -> spaces.Box:
    """``Box(-1, 1, (rows, 5))`` float32 of one AV."""
    return spaces.Box(-1.0, 1.0, (rows, len(FEATURES)), dtype=np.float32)


def kinematic_observations(
    xy: np.ndarray,
    vel: np.ndarray,
    s: np.ndarray,
    ego: np.ndarray,
    rows: int = ROWS,
    road_length: float = 1000.0,
    x_range: float = 100.0,
    y_range: float = 12.0,
    v_range: float = 40.0,
) -> np.ndarray:
    """Observations ``(len(ego), rows, 5)`` float32 for the vehicles at indices ``ego``.

    ``xy``/``vel`` are ``(n, 2)`` Cartesian positions/velocities of all n vehicles,
    ``s`` their road-frame positions.
    """
    n = len(xy)
    k = len(ego)
    out = np.zeros((k, rows, 5), dtype=np.float32)
    if k == 0:
        return out
    out[:, 0, 0] = 1.0
    out[:, 0, 1] = s[ego] / road_length
    out[:, 0, 2] = xy[ego, 1] / y_range
    out[:, 0, 3:5] = vel[ego] / v_range
    if n > 1 and rows > 1:
        d = xy[None, :, :] - xy[ego, None, :]  # (k, n, 2)
        dist = np.hypot(d[..., 0], d[..., 1])
        dist[np.arange(k), ego] = np.inf  # not oneself
        dist[dist > x_range] = np.inf
        m = min(rows - 1, n - 1)
        order = np.argsort(dist, axis=1, kind="stable")[:, :m]
        near = np.take_along_axis(dist, order, axis=1)
        present = np.isfinite(near)
        dv = vel[order] - vel[ego, None, :]
        rel = np.concatenate(
            [present[..., None], d[np.arange(k)[:, None], order] / [x_range, y_range], dv / v_range], axis=-1
        )
        out[:, 1 : 1 + m] = np.where(present[..., None], rel, 0.0)
    np.clip(out, -1.0, 1.0, out=out)
    return out


class KinematicObservation:
    """``kinematic``: the paper's baseline ``(16, 5)`` (see the module docstring)."""

    description = "the paper's baseline: the AV and its 15 nearest vehicles, (16, 5)"
    needs_positions = True
    kernel_modules: tuple[str, ...] = ()

    def space(self, settings: ObservationSettings) -> spaces.Box:
        return observation_space()

    def observe(self, inp: ObservationInput) -> np.ndarray:
        r = inp.readings
        assert r.xy is not None, "kinematic observations need readings with positions"
        return kinematic_observations(r.xy, r.velocity, r.s, inp.ego, rows=ROWS, road_length=inp.lane_map.end_s)


OBSERVATIONS.register("kinematic", KinematicObservation())
