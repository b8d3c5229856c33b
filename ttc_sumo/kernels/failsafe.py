"""Fail-safe braking math of the shield (:mod:`ttc_sumo.safety.shield`), at SUMO-step resolution.

Pure and compiled (numba), no SUMO calls. Time advances in SUMO steps of ``dt`` seconds
with SUMO's default Euler update, which the AVs (speed mode 6) and the background
vehicles follow exactly (checked against libsumo):

* speed: ``v[j] = clamp(v_cmd, v[j-1] - decel * dt, v[j-1] + accel * dt)``, never below 0;
* position: ``x[j] = x[j-1] + v[j] * dt`` (the new speed moves the vehicle).

A **fail-safe** of an ego vehicle is braking in its lane at its own ``decel`` to a
standstill. It *exists* toward a vehicle ahead if, with that vehicle braking at its worst
(``worst``, the model of :mod:`ttc_sumo.safety.worst_case`) from the same moment on (a static
obstacle or a wall never moves), the bumper-to-bumper gap stays above ``margin`` until both
stand (:func:`braking_min_gap`). Braking at its worst is the worst a leader can do: its
position is then the lowest possible at every later time.

* **The invariant** (:func:`failsafe_step` and :func:`max_safe_speed`, between decisions): the
  next speed must keep the fail-safe toward the leader braking *from now*. Full braking always
  keeps it when it held a step before, so the invariant is kept by induction whatever the
  leader does within its worst; :func:`failsafe_start_speeds` is the induction base.
* **A plan** (:func:`plan_min_gap`, at a decision): the ego drives its action's speeds over
  the period while the others drive their predicted speeds (planned AVs their plans,
  background vehicles their current speed); at every step the fail-safe from that step
  must exist, and after the first step even toward the leader braking from now (the
  plan cannot react before it). Deviations of the traffic from the prediction are what
  the invariant catches between decisions.

SUMO-driven followers need a gap that their own car-following model accepts:
:func:`secure_gap` is SUMO's ``MSCFModel::getSecureGap`` (Krauss and every model that does
not override it) with ``brakeGap`` for Euler updates, :func:`idm_secure_gap` IDM's
override; both match libsumo's ``vehicle.getSecureGap`` exactly (tested).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Bound on the steps of a simulated braking manoeuvre (a guard against a zero decel).
_MAX_STEPS = 100_000


@njit(cache=True)
def next_speed(v: float, v_cmd: float, accel: float, decel: float, dt: float) -> float:
    """SUMO's next speed (speed mode 6) after commanding ``v_cmd`` at speed ``v``."""
    lo = max(v - decel * dt, 0.0)
    hi = v + accel * dt
    return min(max(v_cmd, lo), hi)


@njit(cache=True)
def next_speeds(v: np.ndarray, v_cmd: np.ndarray, accel: np.ndarray, decel: np.ndarray, dt: float) -> np.ndarray:
    """:func:`next_speed` of several vehicles."""
    out = np.empty(v.size)
    for k in range(v.size):
        out[k] = next_speed(v[k], v_cmd[k], accel[k], decel[k], dt)
    return out


@njit(cache=True)
def plan_speeds(v: float, v_target: float, accel: float, decel: float, dt: float, out: np.ndarray) -> None:
    """Fill ``out`` (one entry per step) with the speeds of driving toward ``v_target``."""
    for j in range(out.size):
        v = next_speed(v, v_target, accel, decel, dt)
        out[j] = v


@njit(cache=True)
def brake_gap(speed: float, decel: float, dt: float, headway: float) -> float:
    """SUMO's ``MSCFModel::brakeGapEuler``: distance (m) to stand still from ``speed`` braking
    at ``decel`` per step, plus ``speed * headway``."""
    if speed <= 0.0:
        return 0.0
    reduction = decel * dt
    steps = int(speed / reduction)
    return dt * (steps * speed - reduction * steps * (steps + 1) / 2.0) + speed * headway


@njit(cache=True)
def secure_gap(speed: float, leader_speed: float, leader_decel: float, decel: float, headway: float, dt: float):
    """SUMO's ``MSCFModel::getSecureGap``: the gap (bumper to bumper minus the follower's
    ``minGap``) that a follower at ``speed`` with ``decel`` and ``headway`` (tau) needs
    behind a leader at ``leader_speed`` that may brake at ``leader_decel``."""
    max_decel = max(decel, leader_decel)
    return max(0.0, brake_gap(speed, decel, dt, headway) - brake_gap(leader_speed, max_decel, dt, 0.0))


@njit(cache=True)
def idm_secure_gap(speed: float, leader_speed: float, accel: float, decel: float, headway: float) -> float:
    """SUMO's ``MSCFModel_IDM::getSecureGap``: IDM's dynamic desired gap without ``s0``."""
    return max(0.0, speed * headway + speed * (speed - leader_speed) / (2.0 * np.sqrt(accel * decel)))


@njit(cache=True)
def braking_min_gap(
    ego_front: float,
    ego_speed: float,
    ego_decel: float,
    lead_rear: float,
    lead_speed: float,
    lead_decel: float,
    lead_static: bool,
    dt: float,
) -> float:
    """Smallest gap (m), now included, while the ego brakes at ``ego_decel`` and the leader
    at ``lead_decel`` (a static one stays) until both stand.

    Closed form when the leader brakes at least as hard as the ego (the gap then shrinks
    monotonically, or first grows and then shrinks: the minimum is now or at the end);
    otherwise stepped (their paths may come closest mid-way)."""
    ego_stop = ego_front + brake_gap(ego_speed, ego_decel, dt, 0.0)
    if lead_static:
        return min(lead_rear - ego_front, lead_rear - ego_stop)
    if lead_decel >= ego_decel:
        return min(lead_rear - ego_front, lead_rear + brake_gap(lead_speed, lead_decel, dt, 0.0) - ego_stop)
    xe, ve, xl, vl = ego_front, ego_speed, lead_rear, lead_speed
    best = xl - xe
    for _ in range(_MAX_STEPS):
        ve = max(ve - ego_decel * dt, 0.0)
        vl = max(vl - lead_decel * dt, 0.0)
        xe += ve * dt
        xl += vl * dt
        best = min(best, xl - xe)
        if ve <= 0.0:
            break  # a standing ego behind a leader that never moves backward: the gap only grows
    return best


@njit(cache=True)
def gap_after_step(
    ego_front: float,
    v1: float,
    ego_decel: float,
    lead_rear: float,
    lead_speed: float,
    lead_decel: float,
    lead_static: bool,
    dt: float,
) -> float:
    """:func:`braking_min_gap` one step on: the ego drives ``v1`` for the step, the leader brakes
    at ``lead_decel`` through it (a static one stays)."""
    l1 = 0.0 if lead_static else max(lead_speed - lead_decel * dt, 0.0)
    return braking_min_gap(ego_front + v1 * dt, v1, ego_decel, lead_rear + l1 * dt, l1, lead_decel, lead_static, dt)


@njit(cache=True)
def plan_min_gap(
    ego_front: float,
    ego_speed: float,
    ego_prefix: np.ndarray,
    ego_decel: float,
    lead_rear: float,
    lead_speed: float,
    lead_prefix: np.ndarray,
    lead_planned: bool,
    lead_decel: float,
    lead_static: bool,
    lead_sure: bool,
    dt: float,
) -> float:
    """Smallest gap (m) over the fail-safes of a plan (see the module docstring): the ego
    drives ``ego_prefix`` (one speed per step); the leader its ``lead_prefix`` if
    ``lead_planned``, else its current speed (static: stands). From every step on both may
    brake; after the first step also toward the leader braking from now, unless the leader's
    first step is ``lead_sure`` (a planned leader that nothing can brake in that step)."""
    v1 = ego_prefix[0]
    best = np.inf
    if not (lead_sure and lead_planned):
        best = gap_after_step(ego_front, v1, ego_decel, lead_rear, lead_speed, lead_decel, lead_static, dt)
    xe, xl, vl = ego_front, lead_rear, 0.0 if lead_static else lead_speed
    for j in range(ego_prefix.size):
        ve = ego_prefix[j]
        xe += ve * dt
        if not lead_static:
            vl = lead_prefix[j] if lead_planned else vl
            xl += vl * dt
        best = min(best, braking_min_gap(xe, ve, ego_decel, xl, vl, lead_decel, lead_static, dt))
    return best


@njit(cache=True)
def max_safe_speed(
    ego_front: float,
    ego_speed: float,
    ego_accel: float,
    ego_decel: float,
    v_desired: float,
    lead_rear: np.ndarray,
    lead_speed: np.ndarray,
    lead_decel: np.ndarray,
    lead_static: np.ndarray,
    dt: float,
    margin: float,
    tol: float,
) -> float:
    """The highest next speed in ``[v - decel * dt, v_desired]`` after which the fail-safe
    toward every leader braking from now still exists (the least braking that keeps or
    restores the invariant; ``tol`` m/s resolution); full braking if none does."""
    lowest = max(ego_speed - ego_decel * dt, 0.0)
    v_desired = max(min(v_desired, ego_speed + ego_accel * dt), lowest)
    n = lead_rear.size
    rear1 = np.empty(n)
    speed1 = np.empty(n)
    for k in range(n):
        speed1[k] = 0.0 if lead_static[k] else max(lead_speed[k] - lead_decel[k] * dt, 0.0)
        rear1[k] = lead_rear[k] + speed1[k] * dt

    def ok(v1: float) -> bool:
        for k in range(n):
            g = braking_min_gap(
                ego_front + v1 * dt, v1, ego_decel, rear1[k], speed1[k], lead_decel[k], lead_static[k], dt
            )
            if g <= margin:
                return False
        return True

    if ok(v_desired):
        return v_desired
    if not ok(lowest):
        return lowest
    lo, hi = lowest, v_desired
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def _sumo_follower_ok(
    fol_front: float,
    fol_speed: float,
    fol_accel: float,
    fol_decel: float,
    fol_max_speed: float,
    fol_min_gap: float,
    fol_idm: bool,
    ego_rear: float,
    ego_first: float,
    ego_decel: float,
    headway: float,
    dt: float,
    margin: float,
) -> bool:
    """A SUMO-driven new follower after the ego's lane change, one step on (the follower at
    its most, accelerating): the net gap (bumper gap minus its ``minGap``) covers its own
    model's secure gap, and it keeps a fail-safe of its own (one step late) toward the ego."""
    vf = min(fol_speed + fol_accel * dt, fol_max_speed)
    front = fol_front + vf * dt
    rear = ego_rear + ego_first * dt
    gap = rear - front
    if fol_idm:
        need = idm_secure_gap(vf, ego_first, fol_accel, fol_decel, headway)
    else:
        need = secure_gap(vf, ego_first, ego_decel, fol_decel, headway, dt)
    if gap - fol_min_gap < need:
        return False
    late = front + vf * dt  # it reacts one step late
    return braking_min_gap(late, vf, fol_decel, rear, ego_first, ego_decel, False, dt) > margin


@njit(cache=True)
def _new_follower_ok(
    j: int,
    rear: float,
    ve: float,
    prefix: np.ndarray,
    be: float,
    s: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    decel: np.ndarray,
    max_speed: np.ndarray,
    min_gap: np.ndarray,
    idm: np.ndarray,
    planned: bool,
    j_prefix: np.ndarray,
    sure: bool,
    headway: float,
    dt: float,
    margin: float,
) -> bool:
    """Vehicle ``j`` behind the ego in the lane it changes into keeps its gap: an AV its own
    fail-safes toward the ego over ``j_prefix`` (its broadcast plan, or for one not heard the
    worst its dynamics allow: accelerating), a SUMO-driven one :func:`_sumo_follower_ok`. The
    ego's first step is its plan's if ``sure`` (nothing can brake it in that step), else at most
    that: it may be braking from now."""
    if planned:
        return plan_min_gap(s[j], speed[j], j_prefix, decel[j], rear, ve, prefix, True, be, False, sure, dt) > margin
    first = prefix[0] if sure else min(prefix[0], max(ve - be * dt, 0.0))
    return _sumo_follower_ok(
        s[j], speed[j], accel[j], decel[j], max_speed[j], min_gap[j], idm[j], rear, first, be, headway, dt, margin
    )


@njit(cache=True)
def _walls_ok(
    front: float,
    ve: float,
    prefix: np.ndarray,
    be: float,
    barriers: np.ndarray,
    clearance: float,
    dt: float,
    margin: float,
) -> bool:
    """The plan's fail-safes toward the walls ``clearance`` before every lane-0 barrier the
    ego has not passed (one it is already beyond the wall of is a failure)."""
    for b in barriers:
        if front <= b:
            g = plan_min_gap(front, ve, prefix, be, b - clearance, 0.0, prefix, False, 0.0, True, False, dt)
            if g <= margin:
                return False
    return True


@njit(cache=True)
def _first_step_clear(
    j: int,
    front: float,
    v1: float,
    s: np.ndarray,
    length: np.ndarray,
    speed: np.ndarray,
    worst: np.ndarray,
    is_static: np.ndarray,
    dt: float,
) -> bool:
    """A lane change's first step is still driven in the old lane: no contact with vehicle
    ``j`` ahead there (braking at its worst), though the ego leaves before it would
    have to stop behind it. Contact, not the margin: an AV standing just behind an obstacle or
    a standing vehicle must be able to change out of its lane (else it would wait forever)."""
    lead = 0.0 if is_static[j] else max(speed[j] - worst[j] * dt, 0.0)
    return s[j] - length[j] + lead * dt - (front + v1 * dt) > 0.0


@njit(cache=True)
def _first_step_sure(
    e: int,
    lane_from: int,
    v1: float,
    be: float,
    s: np.ndarray,
    length: np.ndarray,
    speed: np.ndarray,
    worst: np.ndarray,
    is_static: np.ndarray,
    lane0: np.ndarray,
    barriers: np.ndarray,
    clearance: float,
    dt: float,
    margin: float,
) -> bool:
    """Whether the supervision lets ego ``e`` (braking at ``be``) drive its plan's first speed
    ``v1`` in the first step, which it still drives in ``lane_from``: the fail-safe one step on
    toward everything ahead there braking at its worst from now, and toward the wall (what
    :func:`max_safe_speed` checks). Then a new follower may count on that step."""
    front = s[e]
    for j in range(s.size):
        if j != e and lane0[j] == lane_from and s[j] > front:
            if gap_after_step(front, v1, be, s[j] - length[j], speed[j], worst[j], is_static[j], dt) <= margin:
                return False
    if lane_from == 0:
        for b in barriers:
            if front <= b and gap_after_step(front, v1, be, b - clearance, 0.0, 0.0, True, dt) <= margin:
                return False
    return True


@njit(cache=True)
def _changes_after(
    j: int,
    front: float,
    ve: float,
    v1: float,
    be: float,
    s: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    worst: np.ndarray,
    max_speed: np.ndarray,
    edges: np.ndarray,
    dt: float,
) -> bool:
    """Whether SUMO decides vehicle ``j``'s lane change of this step after the ego's: both fronts,
    after the step's move, on one of the multi-lane ``edges`` (``(k, 2)`` ranges of ``s``), ``j``'s
    behind the ego's. SUMO's lane changer takes an edge's vehicles front to back and a later one
    sees an earlier one's change (``MSLaneChanger::findCandidate``, ``hoppedVeh``), so such a car
    changes next to the ego only past its own lane changer's gap test. Positions bounded: ``j``
    accelerating or braking at its worst, the ego braking from now or driving ``v1``."""
    j_min = s[j] + max(speed[j] - worst[j] * dt, 0.0) * dt
    j_max = s[j] + min(speed[j] + accel[j] * dt, max_speed[j]) * dt
    e_min = front + min(v1, max(ve - be * dt, 0.0)) * dt
    e_max = front + v1 * dt
    for r in range(edges.shape[0]):
        if edges[r, 0] < j_min and e_max < edges[r, 1]:
            return j_max < e_min
    return False


@njit(cache=True)
def _counts_in(
    j: int,
    lane_to: int,
    change: bool,
    beyond: int,
    ahead: bool,
    ego_rear: float,
    s: np.ndarray,
    lane0: np.ndarray,
    lane1: np.ndarray,
    planned: np.ndarray,
    resolved: np.ndarray,
    known: bool,
    is_static: np.ndarray,
    behind_on_edge: bool,
) -> bool:
    """Whether vehicle ``j`` counts in the ego's target lane after the first step: a heard AV
    where its plan puts it (its final lane once resolved; unresolved, where it is: its own change
    is checked when its turn comes); a SUMO-driven vehicle where it is, or beyond the target lane
    if the ego changes (SUMO may change it in the same step); an AV not heard in every lane it
    can reach, unless it is alongside the ego in another lane while the ego keeps its own (then its
    own shield keeps it out of the ego's lane)."""
    if known or is_static[j]:
        lane_j = lane1[j] if resolved[j] else lane0[j]
        return lane_j == lane_to
    if not planned[j]:
        return lane0[j] == lane_to or (change and lane0[j] == beyond and not behind_on_edge)
    if lane0[j] == lane_to:
        return True
    # alongside, it may be left out only while the ego keeps its lane: its own shield then sees the
    # ego there; two changing into one lane from both sides would each leave the other out
    alongside = not ahead and s[j] > ego_rear
    return abs(lane0[j] - lane_to) == 1 and (change or not alongside)


@njit(cache=True)
def candidate_admissible(
    e: int,
    lane_from: int,
    lane_to: int,
    prefix: np.ndarray,
    s: np.ndarray,
    length: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    decel: np.ndarray,
    worst: np.ndarray,
    max_speed: np.ndarray,
    is_static: np.ndarray,
    min_gap: np.ndarray,
    idm: np.ndarray,
    lane0: np.ndarray,
    lane1: np.ndarray,
    planned: np.ndarray,
    resolved: np.ndarray,
    plan_prefix: np.ndarray,
    heard: np.ndarray,
    worst_prefix: np.ndarray,
    barriers: np.ndarray,
    edges: np.ndarray,
    clearance: float,
    exit_end: float,
    headway: float,
    dt: float,
    margin: float,
) -> bool:
    """Whether ego ``e`` may drive ``prefix`` (its speeds over the decision period) moving
    from road-frame ``lane_from`` to ``lane_to`` at the end of the first step (SUMO moves,
    then changes lanes): :func:`plan_min_gap` toward every vehicle ahead in ``lane_to`` and
    its walls, the first step behind everything in ``lane_from``, and after a lane change
    no overlap and the new followers' gaps (:func:`_new_follower_ok`). A SUMO-driven vehicle
    in the lane beyond ``lane_to`` counts as in ``lane_to`` for a lane change: it may move
    into it in the same step (e.g. a ramp car waiting at the end of the acceleration lane
    while the ego moves from the left lane to the right one), unless it is behind the ego on one
    of ``edges`` (:func:`_changes_after`; none: always). A change into the exit lane
    must start before the first step would carry the ego past ``exit_end``, the end of the
    deceleration lane: SUMO moves it first, and its route does not go on in a main lane.

    The world: ``lane0`` every vehicle's lane now, ``lane1`` after the first step under the
    broadcast plans; a ``planned`` vehicle drives its ``plan_prefix`` row, final if
    ``resolved``, else proposed (an unresolved AV counts in its current lane: its change
    is checked against this plan when its turn comes); ``is_static`` vehicles never move,
    nor do the walls ``clearance`` before the lane-0 ``barriers``. V2V: an AV whose plan the
    ego has not ``heard`` (lost or late) may do the worst its dynamics allow: it counts in every
    lane it can reach in one change, ahead as a vehicle without a plan (its braking covered),
    behind as if it accelerated (``worst_prefix``).
    """
    front, rear, ve, be = s[e], s[e] - length[e], speed[e], decel[e]
    change = lane_to != lane_from
    # whether its first step is its plan's for certain (a new follower may count on it)
    sure = change and _first_step_sure(e, lane_from, prefix[0], be, s, length, speed, worst, is_static, lane0,
                                       barriers, clearance, dt, margin)  # fmt: skip
    beyond = 2 * lane_to - lane_from  # the lane on the far side of the target lane
    for j in range(s.size):
        if j == e:
            continue
        j_rear = s[j] - length[j]
        ahead = j_rear - front > 0.0
        if (
            change
            and lane0[j] == lane_from
            and ahead
            and not _first_step_clear(j, front, prefix[0], s, length, speed, worst, is_static, dt)
        ):
            return False
        # where j drives after the first step: its final lane once resolved; an unresolved AV
        # may still be refused its change, so it counts where it is; a SUMO-driven vehicle
        # beyond the target lane may change into it in the same step (SUMO decides its
        # change without the ego there), so it counts in the target lane too
        known = planned[j] and heard[j]
        behind_on_edge = change and _changes_after(
            j, front, ve, prefix[0], be, s, speed, accel, worst, max_speed, edges, dt
        )
        if not _counts_in(
            j, lane_to, change, beyond, ahead, rear, s, lane0, lane1, planned, resolved, known, is_static,
            behind_on_edge,
        ):  # fmt: skip
            continue
        if ahead:
            g = plan_min_gap(
                front, ve, prefix, be, j_rear, speed[j], plan_prefix[j], known, worst[j], is_static[j], False, dt
            )
            if g <= margin:
                return False
        elif rear - s[j] <= 0.0:
            return False  # overlapping it in that lane
        elif change and not is_static[j]:  # a follower in its own lane keeps its own distance
            j_prefix = plan_prefix[j] if known else worst_prefix[j]
            if not _new_follower_ok(
                j, rear, ve, prefix, worst[e], s, speed, accel, decel, max_speed, min_gap, idm, planned[j], j_prefix,
                sure, headway, dt, margin,
            ):  # fmt: skip
                return False
    leaves = not change or lane_from != 0 or _leaves_lane0_in_time(front, prefix[0], barriers, clearance, exit_end, dt)
    return leaves and (
        lane_to != 0
        or (
            _walls_ok(front, ve, prefix, be, barriers, clearance, dt, margin)
            and (not change or front > exit_end or front + prefix[0] * dt < exit_end - margin)
        )
    )


@njit(cache=True)
def _leaves_lane0_in_time(
    front: float, v1: float, barriers: np.ndarray, clearance: float, exit_end: float, dt: float
) -> bool:
    """A change out of lane 0 happens after the first step's move, which must not reach the end of
    its lane-0 segment: the wall before a barrier it has not passed, else the end of the
    deceleration lane (SUMO would stop it dead there, or take it onto the off-ramp). Reaching, not
    the margin: an AV that stopped at the wall stands the margin before it, and must get out (hard
    seed 7000110: a ramp AV waited there for ever, every LANE_LEFT refused)."""
    end = exit_end if np.isfinite(exit_end) else np.inf
    for b in barriers:
        if front <= b:
            end = min(end, b - clearance)
    return front > end or front + v1 * dt < end


@njit(cache=True)
def _can_change(lane: int, target: int, s: float, adjacent: np.ndarray) -> bool:
    """Whether a vehicle at ``s`` in road-frame ``lane`` can change to the next lane ``target``:
    the main lanes always; lane 0 and 1 only where they run side by side (``adjacent``:
    :attr:`ttc_sumo.road.geometry.Road.adjacent_ranges`)."""
    if abs(target - lane) != 1 or min(lane, target) < 0 or max(lane, target) > 2:
        return False
    if min(lane, target) == 1:
        return True
    for r in range(adjacent.shape[0]):
        if adjacent[r, 0] <= s <= adjacent[r, 1]:
            return True
    return False


@njit(cache=True)
def shield_candidates(
    avs: np.ndarray,
    s: np.ndarray,
    lane: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    decel: np.ndarray,
    max_speed: np.ndarray,
    target_index: np.ndarray,
    target_speeds: np.ndarray,
    adjacent: np.ndarray,
    lane_delta: np.ndarray,
    speed_delta: np.ndarray,
    stops: np.ndarray,
    dt: float,
    steps: int,
):
    """Every AV's plan for every action (the tables of :mod:`ttc_sumo.state.actions`): its lane after
    the first step (a change that cannot happen there keeps the lane, as the env executes
    it), target index, target speed and speeds per step. Shapes ``(m, A)`` and ``(m, A, steps)``."""
    m, n_act = avs.size, lane_delta.size
    last = target_speeds.size - 1
    lane_to = np.empty((m, n_act), dtype=np.int64)
    tindex = np.empty((m, n_act), dtype=np.int64)
    vt = np.empty((m, n_act))
    prefix = np.empty((m, n_act, steps))
    for k in range(m):
        i = avs[k]
        ln = lane[i]
        ti = min(max(target_index[i], 0), last)
        for a in range(n_act):
            tgt = ln + lane_delta[a]
            lane_to[k, a] = tgt if lane_delta[a] != 0 and _can_change(ln, tgt, s[i], adjacent) else ln
            tindex[k, a] = min(max(ti + speed_delta[a], 0), last)
            vt[k, a] = 0.0 if stops[a] else min(target_speeds[tindex[k, a]], max_speed[i])
            plan_speeds(speed[i], vt[k, a], accel[i], decel[i], dt, prefix[k, a])
    return lane_to, tindex, vt, prefix


@njit(cache=True)
def _rank_key(k: int, a: int, a0: int, lane_from: int, goal: int, lane_to, tindex, vt, yield_goal: bool):
    """Sort key of replacing ``a0`` by ``a``: away from the exit last, then the lane and speed
    steps from ``a0``, toward the exit first, faster first, lower index. With ``yield_goal``, a
    blocked change toward the exit is replaced by the slowest such action instead (the AV drops
    back behind what blocks it rather than holding its speed beside it)."""
    toward = np.sign(abs(lane_to[k, a] - goal) - abs(lane_from - goal))
    dist = abs((lane_to[k, a] - lane_from) - (lane_to[k, a0] - lane_from)) + abs(tindex[k, a] - tindex[k, a0])
    if yield_goal and abs(lane_to[k, a0] - goal) < abs(lane_from - goal):
        return (1 if toward > 0 else 0, 0, toward, vt[k, a], a)
    return (1 if toward > 0 else 0, dist, toward, -vt[k, a], a)


@njit(cache=True)
def _seek_gap(
    i: int,
    k: int,
    a0: int,
    ok: np.ndarray,
    lane_from: int,
    lane_to: np.ndarray,
    vt: np.ndarray,
    prefix: np.ndarray,
    s: np.ndarray,
    length: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    decel: np.ndarray,
    worst: np.ndarray,
    max_speed: np.ndarray,
    is_static: np.ndarray,
    min_gap: np.ndarray,
    idm: np.ndarray,
    lane1: np.ndarray,
    planned: np.ndarray,
    plan_prefix: np.ndarray,
    barriers: np.ndarray,
    edges: np.ndarray,
    clearance: float,
    exit_end: float,
    headway: float,
    dt: float,
    margin: float,
) -> int:
    """For ego ``i``'s blocked change ``a0`` toward the exit: the fastest admissible (``ok``) in-lane
    action after which the change is predicted admissible; -1 if none. A prediction for ranking
    only (never for the proof): the world at the next decision has the planned AVs at the end of
    their plans, the others at their current speed, none of them planned then (each counted as
    SUMO-driven); only the ego's row differs between its candidate actions."""
    n, steps = s.size, prefix.shape[2]
    s2, v2, lane2 = s.copy(), speed.copy(), lane1.copy()
    lane2[i] = lane_from
    for j in range(n):
        if j == i or is_static[j]:
            continue
        if planned[j]:
            s2[j] += plan_prefix[j].sum() * dt
            v2[j] = plan_prefix[j][steps - 1]
        else:
            s2[j] += speed[j] * dt * steps
    none = np.zeros(n, dtype=np.bool_)
    wp = np.zeros((n, steps))  # their worst prefixes (the ego's row is never read)
    for j in range(n):
        plan_speeds(v2[j], max_speed[j], accel[j], decel[j], dt, wp[j])
    nxt = np.empty(steps)
    best = -1
    for a in range(ok.size):
        if not (ok[a] and lane_to[k, a] == lane_from and (best < 0 or vt[k, a] > vt[k, best])):
            continue
        s2[i] = s[i] + prefix[k, a].sum() * dt
        v2[i] = prefix[k, a][steps - 1]
        plan_speeds(v2[i], vt[k, a], accel[i], decel[i], dt, nxt)
        if candidate_admissible(
            i, lane_from, lane_to[k, a0], nxt, s2, length, v2, accel, decel, worst, max_speed, is_static, min_gap,
            idm, lane2, lane2, none, none, wp, none, wp, barriers, edges, clearance, exit_end, headway, dt, margin,
        ):  # fmt: skip
            best = a
    return best


@njit(cache=True)
def shield_resolve(
    order: np.ndarray,
    avs: np.ndarray,
    prop: np.ndarray,
    goal: np.ndarray,
    lane_to: np.ndarray,
    tindex: np.ndarray,
    vt: np.ndarray,
    prefix: np.ndarray,
    n_policy_actions: int,
    fallback: int,
    keep_lane: int,
    yield_goal: bool,
    seek: bool,
    s: np.ndarray,
    length: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    decel: np.ndarray,
    worst: np.ndarray,
    max_speed: np.ndarray,
    is_static: np.ndarray,
    min_gap: np.ndarray,
    idm: np.ndarray,
    lane0: np.ndarray,
    heard: np.ndarray,
    worst_prefix: np.ndarray,
    barriers: np.ndarray,
    edges: np.ndarray,
    clearance: float,
    exit_end: float,
    headway: float,
    dt: float,
    margin: float,
):
    """The shield's decision (:meth:`ttc_sumo.safety.shield.Shield.check`) on arrays: AVs at rows
    ``avs`` propose ``prop``; positions ``order`` (into ``avs``) are resolved in turn against
    the broadcast plans; ``heard[k, j]``: AV ``avs[k]`` received vehicle ``j``'s plans (V2V);
    ``worst_prefix``: each vehicle's accelerating speeds (for AVs not heard). With no admissible
    action an AV executes ``fallback``, or with ``keep_lane >= 0`` its proposal if that keeps
    its lane, else action ``keep_lane`` (the step supervisor then brakes only as needed);
    ``yield_goal``: see :func:`_rank_key`.
    Returns ``(executed, kind)``; ``kind`` 0 kept, 1 replaced, 2 fallback."""
    n, m = s.size, avs.size
    lane1 = lane0.copy()
    planned = np.zeros(n, dtype=np.bool_)
    resolved = np.zeros(n, dtype=np.bool_)
    plan_prefix = np.zeros((n, prefix.shape[2]))
    for k in range(m):
        i = avs[k]
        lane1[i] = lane_to[k, prop[k]]
        planned[i] = True
        plan_prefix[i] = prefix[k, prop[k]]
    executed = prop.copy()
    kind = np.zeros(m, dtype=np.int64)
    for q in range(m):
        k = order[q]
        i = avs[k]
        a0 = prop[k]
        chosen = -1
        ok = np.zeros(n_policy_actions, dtype=np.bool_)
        if candidate_admissible(
            i, lane0[i], lane_to[k, a0], prefix[k, a0], s, length, speed, accel, decel, worst, max_speed,
            is_static, min_gap, idm, lane0, lane1, planned, resolved, plan_prefix, heard[k], worst_prefix, barriers,
            edges, clearance, exit_end, headway, dt, margin,
        ):  # fmt: skip
            chosen = a0
        else:
            for a in range(n_policy_actions):
                if a == a0 or not candidate_admissible(
                    i, lane0[i], lane_to[k, a], prefix[k, a], s, length, speed, accel, decel, worst, max_speed,
                    is_static, min_gap, idm, lane0, lane1, planned, resolved, plan_prefix, heard[k], worst_prefix,
                    barriers, edges, clearance, exit_end, headway, dt, margin,
                ):  # fmt: skip
                    continue
                ok[a] = True
                if chosen < 0 or _rank_key(k, a, a0, lane0[i], goal[k], lane_to, tindex, vt, yield_goal) < _rank_key(
                    k, chosen, a0, lane0[i], goal[k], lane_to, tindex, vt, yield_goal
                ):
                    chosen = a
            if seek and chosen >= 0 and abs(lane_to[k, a0] - goal[k]) < abs(lane0[i] - goal[k]):
                best = _seek_gap(
                    i, k, a0, ok, lane0[i], lane_to, vt, prefix, s, length, speed, accel, decel, worst, max_speed,
                    is_static, min_gap, idm, lane1, planned, plan_prefix, barriers, edges, clearance, exit_end,
                    headway, dt, margin,
                )  # fmt: skip
                chosen = best if best >= 0 else chosen
            kind[k] = 1 if chosen >= 0 else 2
            if chosen < 0:
                if keep_lane < 0:
                    chosen = fallback
                else:
                    chosen = a0 if lane_to[k, a0] == lane0[i] else keep_lane
        executed[k] = chosen
        lane1[i] = lane_to[k, chosen]
        plan_prefix[i] = prefix[k, chosen]
        resolved[i] = True
    return executed, kind


@njit(cache=True)
def shield_masks(
    avs: np.ndarray,
    lane_to: np.ndarray,
    prefix: np.ndarray,
    n_policy_actions: int,
    s: np.ndarray,
    length: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    decel: np.ndarray,
    worst: np.ndarray,
    max_speed: np.ndarray,
    is_static: np.ndarray,
    min_gap: np.ndarray,
    idm: np.ndarray,
    lane0: np.ndarray,
    worst_prefix: np.ndarray,
    barriers: np.ndarray,
    edges: np.ndarray,
    clearance: float,
    exit_end: float,
    headway: float,
    dt: float,
    margin: float,
) -> np.ndarray:
    """``(len(avs), n_policy_actions)``: whether each AV's action is admissible whatever the
    other AVs do (:func:`candidate_admissible` with no plan heard: each other AV may do the worst
    its dynamics allow, as under a lost V2V message): the preemptive shield's action mask."""
    n, m = s.size, avs.size
    planned = np.zeros(n, dtype=np.bool_)
    for k in range(m):
        planned[avs[k]] = True
    resolved = np.zeros(n, dtype=np.bool_)
    heard = np.zeros(n, dtype=np.bool_)
    plan_prefix = np.zeros((n, prefix.shape[2]))
    out = np.zeros((m, n_policy_actions), dtype=np.bool_)
    for k in range(m):
        i = avs[k]
        for a in range(n_policy_actions):
            out[k, a] = candidate_admissible(
                i, lane0[i], lane_to[k, a], prefix[k, a], s, length, speed, accel, decel, worst, max_speed,
                is_static, min_gap, idm, lane0, lane0, planned, resolved, plan_prefix, heard, worst_prefix, barriers,
                edges, clearance, exit_end, headway, dt, margin,
            )  # fmt: skip
    return out


@njit(cache=True)
def road_leader(i: int, s: np.ndarray, lane: np.ndarray, length: np.ndarray) -> int:
    """Row of the vehicle ahead of row ``i`` in its road-frame lane whose rear is nearest
    (its front beyond ``i``'s front); -1 if none."""
    best = np.inf
    jb = -1
    for j in range(s.size):
        if j != i and lane[j] == lane[i] and s[j] > s[i]:
            rear = s[j] - length[j]
            if rear < best:
                best = rear
                jb = j
    return jb


@njit(cache=True)
def failsafe_step(
    ego: np.ndarray,
    s: np.ndarray,
    lane: np.ndarray,
    speed: np.ndarray,
    length: np.ndarray,
    worst: np.ndarray,
    static: np.ndarray,
    changer: np.ndarray,
    accel: np.ndarray,
    decel: np.ndarray,
    desired: np.ndarray,
    min_gap: np.ndarray,
    vehicle_accel: np.ndarray,
    barrier: float,
    clearance: float,
    dt: float,
    margin: float,
    tol: float,
):
    """One SUMO step of the invariant for the AVs at rows ``ego`` (``s`` .. ``changer``: arrays
    over every vehicle, road frame; ``accel`` .. ``desired``: one entry per AV): each one's leader
    (:func:`road_leader`), the smallest gap of its fail-safe now (braking at its ``decel`` behind
    the leader braking at its ``worst`` and, in lane 0 before the ``barrier``, before the wall
    ``clearance`` ahead of it; ``inf``: nothing ahead; the monitor's
    number), the least braking next speed up to ``desired`` that keeps the fail-safe one step on
    (:func:`max_safe_speed`), and which vehicles must not change lanes this step: a ``changer``
    (a vehicle SUMO may change lanes) ahead in a lane next to an AV's whose change into it would
    leave that AV no fail-safe one step on, unless SUMO's own lane changer refuses that change
    anyway: after the step's move (the changer at most accelerating at its ``vehicle_accel``) its
    rear would be less than the AV's ``min_gap`` ahead of the AV's front (SUMO calls the AV's
    place overlapping then; holding such a vehicle only kept a queue alongside the AVs standing:
    variant hard/obstacle_at_merge, ramp AVs waiting for ever). Returns ``(leader, gap, safe, block)``."""
    m = ego.size
    leader = np.full(m, -1, dtype=np.int64)
    gap = np.full(m, np.inf)
    safe = np.empty(m)
    block = np.zeros(s.size, dtype=np.bool_)
    rear = np.empty(2)
    spd = np.empty(2)
    dec = np.empty(2)
    stat = np.empty(2, dtype=np.bool_)
    for k in range(m):
        i = ego[k]
        n = 0
        j = road_leader(i, s, lane, length)
        leader[k] = j
        if j >= 0:
            rear[n], spd[n], dec[n], stat[n] = s[j] - length[j], speed[j], worst[j], static[j]
            n += 1
        if lane[i] == 0 and s[i] <= barrier:
            rear[n], spd[n], dec[n], stat[n] = barrier - clearance, 0.0, 0.0, True
            n += 1
        for q in range(n):
            v_lead = 0.0 if stat[q] else spd[q]
            g = braking_min_gap(s[i], speed[i], decel[k], rear[q], v_lead, dec[q], stat[q], dt)
            gap[k] = min(gap[k], g)
        v1 = max_safe_speed(
            s[i], speed[i], accel[k], decel[k], desired[k], rear[:n], spd[:n], dec[:n], stat[:n], dt, margin, tol
        )
        safe[k] = v1
        front1 = s[i] + v1 * dt
        for c in range(s.size):
            if changer[c] and not block[c] and abs(lane[c] - lane[i]) == 1 and s[c] > s[i]:
                c_rear = s[c] - length[c]
                if gap_after_step(s[i], v1, decel[k], c_rear, speed[c], worst[c], False, dt) <= margin:
                    block[c] = c_rear + (speed[c] + vehicle_accel[c] * dt) * dt - front1 >= min_gap[k]
    return leader, gap, safe, block


@njit(cache=True)
def _start_ok(
    v: float,
    i: int,
    j: int,
    wall: float,
    s: np.ndarray,
    speed: np.ndarray,
    length: np.ndarray,
    worst: np.ndarray,
    static: np.ndarray,
    decel: np.ndarray,
    dt: float,
    margin: float,
) -> bool:
    """Whether row ``i`` starting at ``v`` has a fail-safe toward row ``j`` (-1: none) and ``wall``."""
    if j >= 0:
        lead = 0.0 if static[j] else speed[j]
        if braking_min_gap(s[i], v, decel[i], s[j] - length[j], lead, worst[j], static[j], dt) <= margin:
            return False
    return not np.isfinite(wall) or braking_min_gap(s[i], v, decel[i], wall, 0.0, 0.0, True, dt) > margin


@njit(cache=True)
def failsafe_start_speeds(
    ego: np.ndarray,
    s: np.ndarray,
    lane: np.ndarray,
    speed: np.ndarray,
    length: np.ndarray,
    worst: np.ndarray,
    static: np.ndarray,
    decel: np.ndarray,
    wall: np.ndarray,
    dt: float,
    margin: float,
    tol: float,
) -> np.ndarray:
    """The induction base: for the AVs at rows ``ego`` (in any order), the highest start speed up
    to their ``speed`` with which each has a fail-safe (braking at its ``decel``) toward its leader
    braking at its ``worst`` and toward its ``wall``; AVs are settled front to back, each behind
    its leader's settled speed (lowered ones to the mm/s below). ``-1`` for an AV that has none
    even standing."""
    speed = speed.copy()
    out = np.empty(ego.size)
    order = np.argsort(-s[ego])
    for q in range(ego.size):
        k = order[q]
        i = ego[k]
        j = road_leader(i, s, lane, length)
        args = (s, speed, length, worst, static, decel, dt, margin)
        hi = speed[i]
        if _start_ok(hi, i, j, wall[k], *args):
            out[k] = hi
        elif not _start_ok(0.0, i, j, wall[k], *args):
            out[k] = -1.0
        else:
            lo = 0.0
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                if _start_ok(mid, i, j, wall[k], *args):
                    lo = mid
                else:
                    hi = mid
            out[k] = np.floor(lo * 1000.0) / 1000.0  # SUMO takes start speeds to the mm/s: never round up
        speed[i] = max(out[k], 0.0)
    return out
