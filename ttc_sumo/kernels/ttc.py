"""Compiled TTC kernels of the observation and of the safety check.

They compute bit-for-bit what the numpy math of :mod:`ttc_reference.ttc` computes: the very same
floating-point operations in the same order (no fastmath), on one vehicle pair at a time,
because numpy's per-call overhead dominates on a few dozen pairs. They only skip the pairs
the numpy code masks out afterwards (vehicles in another lane). The first call of a kernel
compiles it (``cache=True``: later processes load it from ``__pycache__``). All kernels live
in this one file on purpose: numba's on-disk cache notices a change of the file a kernel is
defined in, not of the files its callees come from; for the same reason nothing here reads
module globals of other modules (numba would freeze them into the cached code).

The kernels are split into named helpers. Helpers run once per kernel call are inlined
(``inline="always"``) and the safety check's per-plan TTC is a closure: both measured faster
than the alternatives (real calls, or helpers taking the arrays as arguments per plan).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# -- one vehicle pair: ttc.speed_profile, ttc._relative_ttc, ttc.pair_ttc --------------------------


@njit(cache=True)
def _profile1(v, a, vt):
    """Scalar :func:`ttc_reference.ttc.speed_profile`: ``(v0, a_eff, t_end, v_end)``."""
    v0 = max(v, 0.0)
    if a < 0:
        vt = max(vt, 0.0)
    if (a > 0 and vt > v0) or (a < 0 and vt < v0):
        return v0, a, (vt - v0) / a, vt
    return v0, 0.0, 0.0, v0


@njit(cache=True)
def _relative_ttc1(g0, sign, ve, ae, te, vee, vo, ao, to, veo, horizon):
    """Scalar ``ttc_reference.ttc._relative_ttc`` (same operations, same order)."""
    if g0 <= 0:
        return 0.0
    t1 = min(te, to)
    t2 = max(te, to)
    best = np.inf
    for interval in range(3):
        if interval == 0:
            start, length = 0.0, t1
        elif interval == 1:
            start, length = t1, t2 - t1
        else:
            start, length = t2, np.inf
        tte = min(start, te)
        tto = min(start, to)
        dx = (vo * tto + 0.5 * ao * tto * tto + veo * (start - tto)) - (
            ve * tte + 0.5 * ae * tte * tte + vee * (start - tte)
        )
        dv = (vo + ao * tto) - (ve + ae * tte)
        da = ao * (1.0 if start < to else 0.0) - ae * (1.0 if start < te else 0.0)
        g = g0 + sign * dx
        d = sign * dv
        dd = sign * da
        disc = d * d - 2.0 * dd * g
        denom = math.sqrt(max(disc, 0.0)) - d
        if disc >= 0 and denom > 0 and g > 0:
            tau = 2.0 * g / denom
            if tau <= length and start + tau < best:
                best = start + tau
    return best if best <= horizon else np.inf


@njit(cache=True)
def _pair_ttc1(ego_s, ego_len, ve, ae, te, vee, oth_s, oth_len, vo, ao, to, veo, horizon):
    """Scalar :func:`ttc_reference.ttc.pair_ttc` on normalised profiles (``ego_*`` then ``oth_*``)."""
    gap_ahead = oth_s - oth_len - ego_s
    if gap_ahead > 0:
        return _relative_ttc1(gap_ahead, 1.0, ve, ae, te, vee, vo, ao, to, veo, horizon)
    gap_behind = ego_s - ego_len - oth_s
    return _relative_ttc1(max(gap_behind, 0.0), -1.0, ve, ae, te, vee, vo, ao, to, veo, horizon)


@njit(cache=True)
def _wrap_index(i, n):
    """Numpy's index semantics for one index: negatives count from the end."""
    j = i + n if i < 0 else i
    if j < 0 or j >= n:
        raise IndexError("vehicle index out of range")
    return j


# -- the TTC observation (ttc_observation.ttc_values_many) ------------------------------------------


@njit(cache=True, inline="always")
def _circumstance_profiles(egos, speed, accel, decel, max_speed, target_index, target_speeds):
    """Normalised profiles ``(K, 3, 4)`` of the egos under the observation's circumstances:
    uniform, slowing down toward the previous target speed, speeding up toward the next
    one (capped at ``max_speed``)."""
    last = target_speeds.size - 1
    pe = np.empty((egos.size, 3, 4))
    for k in range(egos.size):
        e = _wrap_index(egos[k], speed.size)
        ti = min(max(target_index[e], 0), last)
        v = speed[e]
        pe[k, 0, 0], pe[k, 0, 1], pe[k, 0, 2], pe[k, 0, 3] = _profile1(v, 0.0, v)
        pe[k, 1, 0], pe[k, 1, 1], pe[k, 1, 2], pe[k, 1, 3] = _profile1(v, -decel[e], target_speeds[max(ti - 1, 0)])
        pe[k, 2, 0], pe[k, 2, 1], pe[k, 2, 2], pe[k, 2, 3] = _profile1(
            v, accel[e], min(target_speeds[min(ti + 1, last)], max_speed[e])
        )
    return pe


@njit(cache=True, inline="always")
def _observe_vehicles(out, egos, pe, s, length, lane, speed, is_static, horizon):
    """Lower the cells ``out[k]`` of each ego to its TTCs against every other vehicle in its
    relative lanes (at their current speed; static obstacles stand still)."""
    for k in range(egos.size):
        e = _wrap_index(egos[k], s.size)
        es, el, le = s[e], length[e], lane[e]
        for j in range(s.size):
            col = le + 1 - lane[j]  # 0 = left (lane + 1), 1 = current, 2 = right (lane - 1)
            if j == e or col < 0 or col > 2:
                continue
            vj = 0.0 if is_static[j] else speed[j]
            vo, ao, to, veo = _profile1(vj, 0.0, vj)
            for c in range(3):
                ve, ae, te, vee = pe[k, c, 0], pe[k, c, 1], pe[k, c, 2], pe[k, c, 3]
                t = _pair_ttc1(es, el, ve, ae, te, vee, s[j], length[j], vo, ao, to, veo, horizon)
                if t < out[k, c, col]:
                    out[k, c, col] = t


@njit(cache=True, inline="always")
def _observe_barriers(out, egos, pe, s, length, lane, barriers, horizon):
    """Lower the cells ``out[k]`` of each ego to its TTCs against the barriers at or ahead of
    it: zero-length static obstacles in lane 0."""
    for k in range(egos.size):
        e = _wrap_index(egos[k], s.size)
        es, el, col = s[e], length[e], lane[e] + 1
        if col < 0 or col > 2:
            continue
        for b in range(barriers.size):
            if es <= barriers[b]:
                for c in range(3):
                    ve, ae, te, vee = pe[k, c, 0], pe[k, c, 1], pe[k, c, 2], pe[k, c, 3]
                    t = _pair_ttc1(es, el, ve, ae, te, vee, barriers[b], 0.0, 0.0, 0.0, 0.0, 0.0, horizon)
                    if t < out[k, c, col]:
                        out[k, c, col] = t


@njit(cache=True, inline="always")
def _zero_absent_lanes(out, exists):
    """Side lanes that do not exist (``exists[k, col]`` False) are TTC 0."""
    for k in range(out.shape[0]):
        for col in (0, 2):
            if not exists[k, col]:
                for c in range(3):
                    out[k, c, col] = 0.0


@njit(cache=True)
def observation_ttc_kernel(
    s,
    length,
    lane,
    speed,
    accel,
    decel,
    max_speed,
    is_static,
    target_index,
    target_speeds,
    barriers,
    idx,
    exists,
    horizon,
):
    """Raw TTCs ``(K, 3 circumstances, 3 relative lanes)`` of :func:`ttc_sumo.observations.ttc_grid.ttc_values_many`.

    ``exists`` ``(K, 3)`` is the lane existence of the relative lanes (column 1, the
    current lane, is ignored: it always exists); a side lane that does not exist is TTC 0.
    """
    if target_speeds.size == 0:
        raise IndexError("Road.target_speeds is empty")
    pe = _circumstance_profiles(idx, speed, accel, decel, max_speed, target_index, target_speeds)
    out = np.full((idx.size, 3, 3), np.inf)
    _observe_vehicles(out, idx, pe, s, length, lane, speed, is_static, horizon)
    _observe_barriers(out, idx, pe, s, length, lane, barriers, horizon)
    _zero_absent_lanes(out, exists)
    return out


@njit(cache=True)
def observation_kernel(
    s,
    length,
    lane,
    speed,
    accel,
    decel,
    max_speed,
    is_static,
    target_index,
    target_speeds,
    barriers,
    idx,
    exists,
    horizon,
    bin_width,
    nb,
):
    """:func:`observation_ttc_kernel` one-hot encoded like ``encode_ttc`` into ``(K, 3, 3, nb)``
    float32 (callers make sure ``horizon / bin_width`` is a sane positive bin count)."""
    values = observation_ttc_kernel(
        s,
        length,
        lane,
        speed,
        accel,
        decel,
        max_speed,
        is_static,
        target_index,
        target_speeds,
        barriers,
        idx,
        exists,
        horizon,
    )
    k_n = idx.size
    out = np.zeros((k_n, 3, 3, max(nb, 0)), dtype=np.float32)
    for k in range(k_n):
        for c in range(3):
            for r in range(3):
                t = values[k, c, r]
                if t < horizon and nb > 0:
                    b = min(max(np.int64(math.floor(t / bin_width)), 0), nb - 1)
                    out[k, c, r, b] = 1.0
    return out


# -- candidate plans in a world of circumstances (scs._plans_ttc, scs.SafetyCheck) -----------------


@njit(cache=True)
def _normalised_world(v, a, vt, wv, wa, wt, wve, same):
    """Normalise ``(3, n)`` world profiles into ``w*``; ``same[j]``: all three identical."""
    for j in range(v.shape[1]):
        for c in range(3):
            wv[c, j], wa[c, j], wt[c, j], wve[c, j] = _profile1(v[c, j], a[c, j], vt[c, j])
        same[j] = True
        for c in range(1, 3):
            if wv[c, j] != wv[0, j] or wa[c, j] != wa[0, j] or wt[c, j] != wt[0, j] or wve[c, j] != wve[0, j]:
                same[j] = False


@njit(cache=True)
def _candidate_ttc1(e, c_lane, ve, ae, te, vee, s, length, wlane, wv, wa, wt, wve, same, barriers, horizon):
    """Minimum TTC of ego ``e`` with normalised profile ``(ve, ae, te, vee)`` in lane ``c_lane``
    against every other vehicle of that lane (minimum over its three world circumstances,
    one evaluation if they are identical) and the barriers at or ahead of it in lane 0."""
    es, el = s[e], length[e]
    best = np.inf
    for j in range(s.size):
        if j == e or wlane[j] != c_lane:
            continue
        for c in range(1 if same[j] else 3):
            t = _pair_ttc1(es, el, ve, ae, te, vee, s[j], length[j], wv[c, j], wa[c, j], wt[c, j], wve[c, j], horizon)
            if t < best:
                best = t
        if best == 0.0:  # TTCs are >= 0
            return 0.0
    if c_lane == 0:
        for b in range(barriers.size):
            if es <= barriers[b]:
                t = _pair_ttc1(es, el, ve, ae, te, vee, barriers[b], 0.0, 0.0, 0.0, 0.0, 0.0, horizon)
                if t < best:
                    best = t
    return best


@njit(cache=True)
def plans_ttc_kernel(s, length, barriers, egos, c_lane, c_v, c_a, c_vt, c_ok, wlane, pv, pa, pvt, horizon):
    """TTC ``(K, m)`` of candidate plans ``c_*`` ``(K, m)`` of ``egos`` in the world
    ``(wlane (n,), pv / pa / pvt (3, n))``; 0 where ``c_ok`` is False (``scs._plans_ttc``)."""
    n = s.size
    wv, wa, wt, wve = np.empty((3, n)), np.empty((3, n)), np.empty((3, n)), np.empty((3, n))
    same = np.empty(n, dtype=np.bool_)
    _normalised_world(pv, pa, pvt, wv, wa, wt, wve, same)
    k_n, m = c_lane.shape
    out = np.zeros((k_n, m))
    for k in range(k_n):
        e = _wrap_index(egos[k], n)
        for q in range(m):
            if c_ok[k, q]:
                ve, ae, te, vee = _profile1(c_v[k, q], c_a[k, q], c_vt[k, q])
                out[k, q] = _candidate_ttc1(
                    e, c_lane[k, q], ve, ae, te, vee, s, length, wlane, wv, wa, wt, wve, same, barriers, horizon
                )
    return out


@njit(cache=True)
def choose_action(ttcs, proposed, idle, tie_rtol):
    """The safety check's choice among actions of TTCs ``ttcs``: the highest TTC; ties (within
    ``tie_rtol`` relative, exact for ``inf``) keep ``proposed``, then ``idle``, then the lowest index."""
    best = ttcs[0]
    for a in range(1, ttcs.size):
        if ttcs[a] > best:
            best = ttcs[a]
    tie = np.empty(ttcs.size, dtype=np.bool_)
    for a in range(ttcs.size):
        tie[a] = ttcs[a] == best if math.isinf(best) else ttcs[a] >= best - tie_rtol * max(1.0, abs(best))
    if tie[proposed]:
        return proposed
    if tie[idle]:
        return idle
    for a in range(ttcs.size):
        if tie[a]:
            return a
    return proposed  # unreachable: the maximum ties with itself


# -- the safety check (scs.SafetyCheck.check) ------------------------------------------------------
# Plans: (p_lane, p_occ, p_ok, pe) of every AV k and action a (_action_plans); the world: wlane and the
# normalised profiles wv / wa / wt / wve (3, n) plus `same` (_circumstance_world, _normalised_world).


@njit(cache=True, inline="always")
def _action_plans(
    lane, speed, accel, decel, max_speed, target_index, target_speeds, avs, exist_left, exist_right, actions, n_act
):
    """Plans of every AV ``avs[k]`` for every action ``a < n_act`` (:func:`ttc_sumo.safety.scs.plan_for_action`):
    ``(p_lane, p_occ, p_ok, pe)``, the ``(K, n_act)`` target lane, lane broadcast to the others
    (the current one if the target lane does not exist) and whether the target lane exists, and
    the ``(K, n_act, 4)`` normalised speed profile. ``actions`` is ``actions.ACTION_TABLE``."""
    k_n = avs.size
    last = target_speeds.size - 1
    p_lane = np.empty((k_n, n_act), dtype=np.int64)
    p_occ = np.empty((k_n, n_act), dtype=np.int64)
    p_ok = np.empty((k_n, n_act), dtype=np.bool_)
    pe = np.empty((k_n, n_act, 4))
    for k in range(k_n):
        i = avs[k]
        ln0 = lane[i]
        ti0 = min(max(target_index[i], 0), last)
        v = speed[i]
        for a in range(n_act):
            d = actions[0, a]
            ok = True if d == 0 else (exist_left[k] if d > 0 else exist_right[k])
            ti = min(max(ti0 + actions[1, a], 0), last)
            vt = 0.0 if actions[2, a] != 0 else min(target_speeds[ti], max_speed[i])
            acc = accel[i] if vt > v else (-decel[i] if vt < v else 0.0)
            p_lane[k, a] = ln0 + d
            p_ok[k, a] = ok
            p_occ[k, a] = ln0 + d if ok else ln0
            pe[k, a, 0], pe[k, a, 1], pe[k, a, 2], pe[k, a, 3] = _profile1(v, acc, vt)
    return p_lane, p_occ, p_ok, pe


@njit(cache=True, inline="always")
def _circumstance_world(lane, speed, accel, decel, max_speed, is_static, circumstance_dv):
    """The world without plans (``scs._world``), normalised: ``(wlane, wv, wa, wt, wve, same)``.

    Every vehicle stays in its lane under the three circumstances: uniform, accelerating
    toward ``+circumstance_dv`` (capped at ``max_speed``), decelerating toward
    ``-circumstance_dv`` (at least 0); static obstacles stand still.
    """
    n = speed.size
    pv, pa, pvt = np.empty((3, n)), np.empty((3, n)), np.empty((3, n))
    for j in range(n):
        moving = not is_static[j]
        v = speed[j] if moving else 0.0
        pv[0, j], pv[1, j], pv[2, j] = v, v, v
        pa[0, j] = 0.0
        pa[1, j] = accel[j] if moving else 0.0
        pa[2, j] = -decel[j] if moving else 0.0
        pvt[0, j], pvt[1, j], pvt[2, j] = v, min(v + circumstance_dv, max_speed[j]), max(v - circumstance_dv, 0.0)
    wv, wa, wt, wve = np.empty((3, n)), np.empty((3, n)), np.empty((3, n)), np.empty((3, n))
    same = np.empty(n, dtype=np.bool_)
    _normalised_world(pv, pa, pvt, wv, wa, wt, wve, same)
    return lane.copy(), wv, wa, wt, wve, same


@njit(cache=True)
def _broadcast(k, a, avs, p_occ, pe, wlane, wv, wa, wt, wve, same):
    """AV ``avs[k]`` broadcasts its plan for action ``a``: the others see it in that plan's lane
    with that plan's speed profile (in every circumstance)."""
    j = avs[k]
    wlane[j] = p_occ[k, a]
    for c in range(3):
        wv[c, j], wa[c, j], wt[c, j], wve[c, j] = pe[k, a, 0], pe[k, a, 1], pe[k, a, 2], pe[k, a, 3]
    same[j] = True


@njit(cache=True, inline="always")
def _priority_order(ttc):
    """Positions sorted by ``ttc`` ascending, ties in position order (stable insertion sort)."""
    order = np.arange(ttc.size)
    for q in range(1, ttc.size):
        cur = order[q]
        p = q
        while p > 0 and ttc[order[p - 1]] > ttc[cur]:
            order[p] = order[p - 1]
            p -= 1
        order[p] = cur
    return order


@njit(cache=True, inline="always")
def _resolve(
    prop,
    n_act,
    idle,
    threshold,
    tie_rtol,
    avs,
    p_lane,
    p_occ,
    p_ok,
    pe,
    s,
    length,
    wlane,
    wv,
    wa,
    wt,
    wve,
    same,
    barriers,
    horizon,
):
    """Algorithm 2 once everyone's proposed plan is broadcast: the initial TTC of every AV, the
    priority order (TTC ascending, ties by position), then in that order an AV whose plan's TTC
    given the plans broadcast so far is below ``threshold`` takes the action of highest TTC
    (:func:`choose_action`) and broadcasts it; the final TTCs. Returns the tuple of
    :func:`safety_check_kernel`."""

    # A closure over the arrays: measurably faster than a top-level helper taking them as arguments.
    def plan_ttc(k, a):
        if not p_ok[k, a]:
            return 0.0
        ve, ae, te, vee = pe[k, a, 0], pe[k, a, 1], pe[k, a, 2], pe[k, a, 3]
        return _candidate_ttc1(
            avs[k], p_lane[k, a], ve, ae, te, vee, s, length, wlane, wv, wa, wt, wve, same, barriers, horizon
        )

    k_n = avs.size
    initial = np.empty(k_n)
    for k in range(k_n):
        initial[k] = plan_ttc(k, prop[k])
    order = _priority_order(initial)
    executed = prop.copy()
    n_rec = 0
    rec_k = np.empty(k_n, dtype=np.int64)
    rec_chosen = np.empty(k_n, dtype=np.int64)
    rec_before = np.empty(k_n)
    rec_after = np.empty(k_n)
    ttcs = np.empty(n_act)
    for q in range(k_n):
        k = order[q]
        a0 = prop[k]
        if n_rec == 0 and initial[k] >= threshold:
            break  # ascending order and an unchanged world: nobody else is below the threshold
        # Unchanged world so far: the TTC of the proposed action is still the initial one.
        before = initial[k] if n_rec == 0 else plan_ttc(k, a0)
        if before >= threshold:
            continue
        for a in range(n_act):
            ttcs[a] = before if a == a0 else plan_ttc(k, a)
        chosen = choose_action(ttcs, a0, idle, tie_rtol)
        if chosen != a0:
            executed[k] = chosen
            _broadcast(k, chosen, avs, p_occ, pe, wlane, wv, wa, wt, wve, same)
            rec_k[n_rec], rec_chosen[n_rec] = k, chosen
            rec_before[n_rec], rec_after[n_rec] = before, ttcs[chosen]
            n_rec += 1
    final = initial.copy()
    for k in range(k_n if n_rec else 0):  # without replacements the world is unchanged
        final[k] = plan_ttc(k, executed[k])
    return initial, order, executed, n_rec, rec_k, rec_chosen, rec_before, rec_after, final


@njit(cache=True)
def safety_check_kernel(
    s,
    length,
    lane,
    speed,
    accel,
    decel,
    max_speed,
    is_static,
    target_index,
    target_speeds,
    barriers,
    avs,
    prop,
    exist_left,
    exist_right,
    actions,
    n_actions,
    idle,
    threshold,
    horizon,
    circumstance_dv,
    tie_rtol,
):
    """``SafetyCheck.check`` (Algorithms 1-2) on arrays, for AVs ``avs`` (sorted snapshot
    indices, already wrapped into ``0..n-1``) proposing ``prop``; ``exist_left`` /
    ``exist_right`` ``(K,)``: whether lane ``+1`` / ``-1`` exists at each AV's ``s``.

    Actions are ``0..n_actions - 1``, defined by the columns of ``actions``, the
    ``(3, n)`` :data:`ttc_sumo.state.actions.ACTION_TABLE` (passed in, never read as a global):
    lane change (+1 = left, whose existence is ``exist_left``), target-index step (clamped),
    whether to aim at speed 0 (decelerating at ``decel``); ties prefer the proposed action,
    then ``idle``. Returns ``(initial, order, executed, n_rec, rec_k, rec_chosen, rec_before,
    rec_after, final)``: positions ``k`` index ``avs``; the first ``n_rec`` entries of
    ``rec_*`` are the replacements in priority order.
    """
    if target_speeds.size == 0:
        raise IndexError("Road.target_speeds is empty")
    if actions.shape[0] != 3 or actions.shape[1] < n_actions:
        raise IndexError("the action table has no column for every action")
    p_lane, p_occ, p_ok, pe = _action_plans(
        lane,
        speed,
        accel,
        decel,
        max_speed,
        target_index,
        target_speeds,
        avs,
        exist_left,
        exist_right,
        actions,
        n_actions,
    )
    # Everyone's proposed plan is broadcast; the other vehicles get the three circumstances.
    wlane, wv, wa, wt, wve, same = _circumstance_world(lane, speed, accel, decel, max_speed, is_static, circumstance_dv)
    for k in range(avs.size):
        _broadcast(k, prop[k], avs, p_occ, pe, wlane, wv, wa, wt, wve, same)
    return _resolve(
        prop,
        n_actions,
        idle,
        threshold,
        tie_rtol,
        avs,
        p_lane,
        p_occ,
        p_ok,
        pe,
        s,
        length,
        wlane,
        wv,
        wa,
        wt,
        wve,
        same,
        barriers,
        horizon,
    )
