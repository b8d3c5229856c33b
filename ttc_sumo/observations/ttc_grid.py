"""The paper's 3x3x10 TTC observation of an AV, computed from a :class:`TrafficSnapshot`.

Layout of one observation ``obs[c, k, b]`` (float32):

* axis 0 ``c`` -- driving circumstance of the AV:
  0 = keeps its current speed (uniform),
  1 = slows down: brakes at its ``decel`` toward the previous target speed
  ``target_speeds[max(target_index - 1, 0)]`` and then holds it,
  2 = speeds up: accelerates at its ``accel`` toward the next target speed
  ``target_speeds[min(target_index + 1, last)]`` (capped at ``max_speed``), then holds it.
  A target on the wrong side of the current speed means the speed is simply held.
* axis 1 ``k`` -- lane relative to the AV: 0 = left (road-frame ``lane + 1``),
  1 = current lane, 2 = right (``lane - 1``).
* axis 2 ``b`` -- one-hot TTC bin: the smallest TTC of the (circumstance, lane) cell falls
  in bin ``floor(ttc / bin_width)``; the row is all zeros if that TTC is ``>= horizon``.

Threat model of a cell (the AV is imagined to be in that lane right now, lane changes
being immediate):

* every other vehicle in that lane (background, other AVs, static obstacles) --
  vehicles ahead the AV may run into and vehicles behind that may run into the AV. All
  vehicles of the lane are evaluated, not only the nearest leader/follower: vectorised
  this costs the same, and it is never less conservative (it equals the nearest-only
  value unless a farther vehicle's projected trajectory would be reached first).
  Other vehicles move at their current speed; static obstacles stand still.
* a vehicle overlapping the AV longitudinally (bumper-to-bumper gap ``<= 0`` on either
  side) means certain collision: TTC 0.
* a barrier of :attr:`Road.barriers` (end of the acceleration lane) is a zero-length
  static obstacle in lane 0, counted in the lane-0 cell when the AV's front is at or
  before it. The end of lane 0 without a barrier (deceleration lane continuing to the
  off-ramp) is not a threat.
* a side lane that does not exist at the AV's ``s`` (:meth:`Road.lane_exists`, or
  outside lanes 0..2) is certain collision: TTC 0. The AV's current lane is always
  taken to exist (it may legitimately be on the ramp, before lane 0's first segment).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces

from ttc_sumo.kernels import ttc as ttc_kernels
from ttc_sumo.kernels.ttc import observation_kernel, observation_ttc_kernel
from ttc_sumo.observations.base import OBSERVATIONS, ObservationInput, ObservationSettings
from ttc_sumo.road.geometry import Road
from ttc_sumo.state.snapshot import TrafficSnapshot, snapshot_columns

DEFAULT_HORIZON = 10.0
DEFAULT_BIN_WIDTH = 1.0
#: Number of TTC bins of the default observation (3 x 3 x DEFAULT_BINS).
DEFAULT_BINS = round(DEFAULT_HORIZON / DEFAULT_BIN_WIDTH)

UNIFORM, SLOW_DOWN, SPEED_UP = 0, 1, 2
LEFT, CURRENT, RIGHT = 0, 1, 2
#: Road-frame lane offset of each relative-lane column (left, current, right).
LANE_OFFSETS = np.array([1, 0, -1])


def n_bins(horizon: float, bin_width: float) -> int:
    """Number of one-hot TTC bins."""
    return round(horizon / bin_width)


def encode_ttc(ttc_values: np.ndarray, horizon: float = 10.0, bin_width: float = 1.0) -> np.ndarray:
    """One-hot encode TTCs ``(...,)`` into ``(..., n_bins)`` float32 (zeros if ``>= horizon``)."""
    t = np.asarray(ttc_values, dtype=float)
    nb = n_bins(horizon, bin_width)
    hit = t < horizon
    b = np.floor(np.where(hit, t, 0.0) / bin_width).astype(np.int64)
    b = np.minimum(np.maximum(b, 0), nb - 1)
    return ((np.arange(nb) == b[..., None]) & hit[..., None]).astype(np.float32)


def _kernel_args(snap: TrafficSnapshot, road: Road, idx: np.ndarray) -> tuple:
    """Arguments of the observation kernels: snapshot columns, road, egos, lane existence.

    Lane existence of the three relative lanes is looked up in one :meth:`Road.lane_exists`
    call for all egos (the kernel ignores the current-lane column: it always exists).
    """
    cols = snapshot_columns(snap, road)
    s, lane = cols[0], cols[2]
    exists = road.lane_exists(lane[idx][:, None] + LANE_OFFSETS[None, :], s[idx][:, None])
    return (*cols, idx, np.ascontiguousarray(exists, dtype=bool))


def ttc_values_many(
    snap: TrafficSnapshot, road: Road, av_indices: Sequence[int] | np.ndarray, horizon: float = 10.0
) -> np.ndarray:
    """Raw TTCs ``(k, 3, 3)`` in seconds (``inf`` = none within horizon) for many AVs.

    Runs on a compiled kernel (:func:`ttc_sumo.kernels.ttc.observation_ttc_kernel`) that gives
    bit-for-bit the result of the vectorised numpy formulation (:func:`ttc_reference.ttc.pair_ttc`
    of the AVs' circumstance profiles against every vehicle, masked by lane; frozen in
    ``ttc_reference``).
    """
    idx = np.ascontiguousarray(av_indices, dtype=np.int64).reshape(-1)
    if idx.size == 0:
        return np.zeros((0, 3, 3))
    return observation_ttc_kernel(*_kernel_args(snap, road, idx), float(horizon))


def ttc_values(
    snap: TrafficSnapshot, road: Road, av_index: int, horizon: float = 10.0, bin_width: float = 1.0
) -> np.ndarray:
    """Raw TTCs ``(3, 3)`` (circumstance x relative lane) of one AV; ``inf`` = none.

    ``bin_width`` is accepted for signature symmetry with :func:`ttc_grid` and unused.
    """
    del bin_width
    return ttc_values_many(snap, road, [av_index], horizon)[0]


def ttc_observations(
    snap: TrafficSnapshot,
    road: Road,
    av_indices: Sequence[int] | np.ndarray,
    horizon: float = 10.0,
    bin_width: float = 1.0,
) -> np.ndarray:
    """One-hot TTC observations ``(k, 3, 3, n_bins)`` float32 for many AVs at once."""
    nb = n_bins(horizon, bin_width)
    idx = np.ascontiguousarray(av_indices, dtype=np.int64).reshape(-1)
    if idx.size == 0 or not (bin_width > 0 and horizon / bin_width < 1e15):
        return encode_ttc(ttc_values_many(snap, road, idx, horizon), horizon, bin_width)
    # Values and one-hot encoding (as encode_ttc) in one compiled call.
    return observation_kernel(*_kernel_args(snap, road, idx), float(horizon), float(bin_width), nb)


def ttc_grid(
    snap: TrafficSnapshot, road: Road, av_index: int, horizon: float = 10.0, bin_width: float = 1.0
) -> np.ndarray:
    """One-hot TTC observation ``(3, 3, n_bins)`` float32 of one AV."""
    return ttc_observations(snap, road, [av_index], horizon, bin_width)[0]


def observation_space(horizon: float = DEFAULT_HORIZON, bin_width: float = DEFAULT_BIN_WIDTH) -> spaces.Box:
    """``Box(0, 1, (3, 3, n_bins))`` float32 of one AV."""
    return spaces.Box(0.0, 1.0, (3, 3, n_bins(horizon, bin_width)), dtype=np.float32)


class TtcGridObservation:
    """``ttc``: the paper's ``(3, 3, n_bins)`` one-hot TTC grid (see the module docstring)."""

    description = "the paper's TTC grid: 3 circumstances x 3 lanes x one-hot TTC bins, (3, 3, 10)"
    needs_positions = False
    kernel_modules: tuple[str, ...] = (ttc_kernels.__file__,)

    def space(self, settings: ObservationSettings) -> spaces.Box:
        return observation_space(settings.ttc_horizon, settings.ttc_bin_width)

    def observe(self, inp: ObservationInput) -> np.ndarray:
        s = inp.settings
        return ttc_observations(inp.snapshot(), inp.lane_map.road, inp.ego, s.ttc_horizon, s.ttc_bin_width)


OBSERVATIONS.register("ttc", TtcGridObservation())
