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

from ttc_reference.ttc import pair_ttc
from ttc_sumo.road.geometry import Road
from ttc_sumo.state.snapshot import TrafficSnapshot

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


def pairwise_ttc(
    snap: TrafficSnapshot,
    road: Road,
    ego_idx: np.ndarray,
    cand_v: np.ndarray,
    cand_a: np.ndarray,
    cand_vt: np.ndarray,
    oth_v: np.ndarray,
    oth_a: np.ndarray,
    oth_vt: np.ndarray,
    horizon: float = 10.0,
) -> tuple[np.ndarray, np.ndarray]:
    """TTC of each ego speed profile against every vehicle and lane-0 barrier.

    Args:
        ego_idx: ``(K,)`` snapshot indices of the egos.
        cand_v, cand_a, cand_vt: ``(K, m)`` candidate ego speed profiles (start speed,
            signed acceleration, target speed).
        oth_v, oth_a, oth_vt: ``(C, n)`` speed profiles of every snapshot vehicle under
            ``C`` circumstances; the minimum over circumstances is taken.
        horizon: TTCs beyond it are ``inf``.

    Returns:
        ``(ttc, relevant)``: ``ttc`` is ``(K, m, n + n_barriers)``, the TTC as if the ego
        shared a lane with each vehicle (columns ``n:`` are the barriers, zero-length
        static obstacles); ``relevant`` ``(K, n + n_barriers)`` is False for the ego
        itself and for barriers behind the ego's front. Lanes are not looked at here.
    """
    ego_idx = np.asarray(ego_idx, dtype=np.int64)
    k = ego_idx.size
    n = len(snap)
    barriers = np.asarray(road.barriers, dtype=float).reshape(-1)
    nb = barriers.size
    if nb:
        zeros_b = np.zeros((oth_v.shape[0], nb))
        s_all = np.concatenate([snap.s, barriers])
        len_all = np.concatenate([snap.length, np.zeros(nb)])
        oth_v = np.concatenate([oth_v, zeros_b], axis=1)
        oth_a = np.concatenate([oth_a, zeros_b], axis=1)
        oth_vt = np.concatenate([oth_vt, zeros_b], axis=1)
    else:
        s_all, len_all = snap.s, snap.length
    ego_s = snap.s[ego_idx]
    # Axes (C, K, m, N); the circumstance axis leads so its reduction is cheap.
    ttc = pair_ttc(
        ego_s[:, None, None],
        snap.length[ego_idx][:, None, None],
        cand_v[:, :, None],
        cand_a[:, :, None],
        cand_vt[:, :, None],
        s_all,
        len_all,
        oth_v[:, None, None, :],
        oth_a[:, None, None, :],
        oth_vt[:, None, None, :],
        horizon,
    ).min(axis=0)
    relevant = np.ones((k, n + nb), dtype=bool)
    relevant[np.arange(k), ego_idx] = False
    if nb:
        relevant[:, n:] = ego_s[:, None] <= barriers[None, :]
    return ttc, relevant


def with_barrier_lanes(road: Road, lanes: np.ndarray) -> np.ndarray:
    """Append the barriers' lane (0) to an ``(n,)`` lane array."""
    nb = np.asarray(road.barriers).size
    return np.concatenate([np.asarray(lanes), np.zeros(nb, dtype=np.asarray(lanes).dtype)])


def candidate_ttc(
    snap: TrafficSnapshot,
    road: Road,
    ego_idx: np.ndarray,
    cand_lane: np.ndarray,
    cand_v: np.ndarray,
    cand_a: np.ndarray,
    cand_vt: np.ndarray,
    oth_lane: np.ndarray,
    oth_v: np.ndarray,
    oth_a: np.ndarray,
    oth_vt: np.ndarray,
    horizon: float = 10.0,
) -> np.ndarray:
    """Minimum TTC ``(K, m)`` of candidate (lane, speed profile) plans of egos.

    ``cand_*`` are ``(K, m)``; ``oth_lane`` ``(n,)`` is the lane of every snapshot vehicle
    during the evaluation and ``oth_*`` ``(C, n)`` their profiles (see
    :func:`pairwise_ttc`). The minimum runs over the vehicles in the candidate lane (the
    ego excluded) and the barriers at or ahead of the ego in lane 0. Lane existence is
    *not* checked here. Shared core of the observation and of the safety check.
    """
    ttc, relevant = pairwise_ttc(snap, road, ego_idx, cand_v, cand_a, cand_vt, oth_v, oth_a, oth_vt, horizon)
    lane_all = with_barrier_lanes(road, oth_lane)
    valid = relevant[:, None, :] & (lane_all[None, None, :] == np.asarray(cand_lane)[:, :, None])
    return np.where(valid, ttc, np.inf).min(axis=-1, initial=np.inf)


def _observation_profiles(snap: TrafficSnapshot, road: Road, idx: np.ndarray):
    """Speed profiles ``(K, 3)`` of the AVs under the three circumstances."""
    ts = np.asarray(road.target_speeds, dtype=float)
    last = ts.size - 1
    ti = np.minimum(np.maximum(snap.target_index[idx], 0), last)
    v = snap.speed[idx].astype(float)
    circ_v = np.empty((idx.size, 3))
    circ_v[:] = v[:, None]
    circ_a = np.zeros((idx.size, 3))
    circ_a[:, SLOW_DOWN] = -snap.decel[idx]
    circ_a[:, SPEED_UP] = snap.accel[idx]
    circ_vt = circ_v.copy()
    circ_vt[:, SLOW_DOWN] = ts[np.maximum(ti - 1, 0)]
    circ_vt[:, SPEED_UP] = np.minimum(ts[np.minimum(ti + 1, last)], snap.max_speed[idx])
    return circ_v, circ_a, circ_vt


def ttc_values_many(
    snap: TrafficSnapshot, road: Road, av_indices: Sequence[int] | np.ndarray, horizon: float = 10.0
) -> np.ndarray:
    """Raw TTCs ``(k, 3, 3)`` in seconds (``inf`` = none within horizon) for many AVs."""
    idx = np.asarray(av_indices, dtype=np.int64).reshape(-1)
    if idx.size == 0:
        return np.zeros((0, 3, 3))
    circ_v, circ_a, circ_vt = _observation_profiles(snap, road, idx)
    v_oth = np.where(snap.is_static, 0.0, snap.speed).astype(float)[None, :]
    ttc, relevant = pairwise_ttc(
        snap, road, idx, circ_v, circ_a, circ_vt, v_oth, np.zeros_like(v_oth), v_oth, horizon
    )  # (K, 3 circumstances, N)
    lanes = snap.lane[idx][:, None] + LANE_OFFSETS[None, :]  # (K, 3 relative lanes)
    lane_all = with_barrier_lanes(road, snap.lane)
    valid = relevant[:, None, :] & (lane_all[None, None, :] == lanes[:, :, None])  # (K, 3, N)
    ttc = np.where(valid[:, None], ttc[:, :, None], np.inf).min(axis=-1, initial=np.inf)
    exists = road.lane_exists(lanes, snap.s[idx][:, None])
    exists[:, CURRENT] = True
    return np.where(exists[:, None, :], ttc, 0.0)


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
    return encode_ttc(ttc_values_many(snap, road, av_indices, horizon), horizon, bin_width)


def ttc_grid(
    snap: TrafficSnapshot, road: Road, av_index: int, horizon: float = 10.0, bin_width: float = 1.0
) -> np.ndarray:
    """One-hot TTC observation ``(3, 3, n_bins)`` float32 of one AV."""
    return ttc_observations(snap, road, [av_index], horizon, bin_width)[0]
