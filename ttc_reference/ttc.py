"""Pure time-to-collision (TTC) math, numpy-vectorised, no SUMO types.

Two flavours:

* :func:`ttc_vector` -- the paper's Eq. 2 for 2-D relative position / velocity vectors.
* :func:`gap_ttc` -- longitudinal TTC between a follower and a leader on the same lane
  from the bumper-to-bumper gap, where each vehicle may accelerate (or brake) at a
  constant rate until it reaches a target speed and then holds it. The gap is then a
  piecewise-quadratic function of time with at most two breakpoints (the moments each
  vehicle reaches its target speed); the earliest root is found in closed form.
* :func:`pair_ttc` -- the same for an ego and another vehicle on one lane, whichever of
  the two is ahead (longitudinal overlap = TTC 0).

With both accelerations 0 :func:`gap_ttc` reduces to ``gap / (v_f - v_l)`` when the
follower is faster (``inf`` otherwise), which is what SUMO's ssm device reports as TTC.
"""

from __future__ import annotations

import numpy as np

ArrayLike = np.ndarray | float


def ttc_vector(rel_pos: np.ndarray, rel_vel: np.ndarray) -> np.ndarray:
    """Eq. 2: ``TTC = |R| / (|V| cos<R, V>)`` for arrays of 2-D vectors ``(..., 2)``.

    ``R`` is the other's position minus the ego's, ``V`` the other's velocity minus the
    ego's. The vehicles close on each other iff ``R . V < 0``; then
    ``TTC = -|R|^2 / (R . V)`` (positive). Otherwise (opening, parallel motion or
    ``V = 0``) the TTC is ``inf``. ``R = 0`` gives 0 (already touching).
    """
    r = np.asarray(rel_pos, dtype=float)
    v = np.asarray(rel_vel, dtype=float)
    rr = np.sum(r * r, axis=-1)
    rv = np.sum(r * v, axis=-1)
    closing = rv < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where(closing, -rr / np.where(closing, rv, -1.0), np.inf)
    return np.where(rr == 0, 0.0, ttc)


def speed_profile(v: ArrayLike, a: ArrayLike, vt: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Normalise a "constant acceleration until target speed, then hold" profile.

    Args:
        v: current speed (m/s); negative values are clipped to 0.
        a: signed acceleration (m/s^2).
        vt: target speed (m/s); for braking it is clipped at 0 (speeds never go below 0).

    Returns:
        ``(v0, a_eff, t_end, v_end)``: the clipped start speed, the acceleration actually
        applied on ``[0, t_end)`` (0 if ``a == 0`` or the target is not on the side ``a``
        points to: the speed is then held immediately), the time the target is reached,
        and the speed held afterwards. Arrays broadcast together.
    """
    v0 = np.maximum(np.asarray(v, dtype=float), 0.0)
    a = np.asarray(a, dtype=float)
    vt = np.asarray(vt, dtype=float)
    vt = np.where(a < 0, np.maximum(vt, 0.0), vt)
    valid = ((a > 0) & (vt > v0)) | ((a < 0) & (vt < v0))
    a_eff = np.where(valid, a, 0.0)
    t_end = np.where(valid, (vt - v0) / np.where(valid, a, 1.0), 0.0)
    v_end = np.where(valid, vt, v0)
    return v0, a_eff, t_end, v_end


def _relative_ttc(g0, sign, p_e, p_o, horizon):
    """Core of :func:`gap_ttc`: earliest ``t`` with ``g0 + sign (x_o(t) - x_e(t)) <= 0``.

    ``p_e`` / ``p_o`` are normalised profiles ``(v0, a, t_end, v_end)`` from
    :func:`speed_profile`; ``sign`` is +1 if ``o`` is the leader, -1 if it is the follower.
    The three intervals ``[0, t1], [t1, t2], [t2, inf)`` between the two breakpoints are
    stacked on a leading axis so the root finding runs once (leading-axis reductions are
    much cheaper in numpy than trailing ones on tiny axes).
    """
    ve, ae, te, vee = p_e
    vo, ao, to, veo = p_o
    t1 = np.minimum(te, to)
    t2 = np.maximum(te, to)
    g0 = np.asarray(g0, dtype=float)
    shape = np.broadcast_shapes(t1.shape, g0.shape, np.shape(sign))
    start = np.empty((3, *shape))
    start[0] = 0.0
    start[1] = t1
    start[2] = t2
    length = np.empty((3, *shape))
    length[0] = t1
    length[1] = t2 - t1
    length[2] = np.inf
    # Relative state (o minus e) at the start of each interval; v(t) = v0 + a min(t, T).
    tte = np.minimum(start, te)
    tto = np.minimum(start, to)
    dx = (vo * tto + 0.5 * ao * tto * tto + veo * (start - tto)) - (
        ve * tte + 0.5 * ae * tte * tte + vee * (start - tte)
    )
    dv = (vo + ao * tto) - (ve + ae * tte)
    da = ao * (start < to) - ae * (start < te)
    g = g0 + sign * dx
    d = sign * dv
    dd = sign * da
    # Earliest tau in (0, length] with g + d tau + dd tau^2 / 2 <= 0, for g > 0, via the
    # cancellation-free tau = 2 g / (sqrt(d^2 - 2 dd g) - d): valid for dd of any sign
    # (dd = 0 gives -g / d) whenever the denominator is positive.
    disc = d * d - 2.0 * dd * g
    denom = np.sqrt(np.maximum(disc, 0.0)) - d
    ok = (disc >= 0) & (denom > 0) & (g > 0)
    tau = 2.0 * g / np.where(ok, denom, 1.0)
    ok &= tau <= length
    best = np.where(ok, start + tau, np.inf).min(axis=0)
    best = np.where(best <= horizon, best, np.inf)
    return np.where(g0 <= 0, 0.0, best)


def gap_ttc(
    gap: ArrayLike,
    v_f: ArrayLike,
    a_f: ArrayLike,
    vt_f: ArrayLike,
    v_l: ArrayLike,
    a_l: ArrayLike,
    vt_l: ArrayLike,
    horizon: float = np.inf,
) -> np.ndarray:
    """Longitudinal TTC of a follower ``f`` behind a leader ``l`` (broadcasting).

    Args:
        gap: bumper-to-bumper gap, leader rear minus follower front (m).
        v_f, a_f, vt_f: follower speed, signed acceleration and target speed.
        v_l, a_l, vt_l: leader speed, signed acceleration and target speed.
        horizon: only collisions at ``t <= horizon`` count.

    Each vehicle applies its acceleration until its speed reaches the target speed and
    holds it afterwards (see :func:`speed_profile`). Returns the earliest ``t > 0`` with
    ``gap(t) <= 0``, ``0`` where the gap is already ``<= 0``, and ``inf`` where no
    collision happens within ``horizon``. Exact piecewise-quadratic solution: the gap is
    quadratic on each interval between the breakpoints where a vehicle reaches its target.
    """
    return _relative_ttc(gap, 1.0, speed_profile(v_f, a_f, vt_f), speed_profile(v_l, a_l, vt_l), horizon)


def uniform_gap_ttc(gap: ArrayLike, v_f: ArrayLike, v_l: ArrayLike) -> np.ndarray:
    """Constant-speed TTC ``gap / (v_f - v_l)`` if ``v_f > v_l`` else ``inf`` (SUMO ssm)."""
    g = np.asarray(gap, dtype=float)
    dv = np.asarray(v_f, dtype=float) - np.asarray(v_l, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where(dv > 0, g / np.where(dv > 0, dv, 1.0), np.inf)
    return np.where(g <= 0, 0.0, ttc)


def pair_ttc(
    ego_s: ArrayLike,
    ego_len: ArrayLike,
    ego_v: ArrayLike,
    ego_a: ArrayLike,
    ego_vt: ArrayLike,
    oth_s: ArrayLike,
    oth_len: ArrayLike,
    oth_v: ArrayLike,
    oth_a: ArrayLike,
    oth_vt: ArrayLike,
    horizon: float = np.inf,
) -> np.ndarray:
    """TTC between an ego and another vehicle assumed to share a lane (broadcasting).

    ``*_s`` are front-bumper positions, ``*_len`` lengths. If the other is entirely ahead
    (its rear beyond the ego's front) the ego is the follower; if it is entirely behind,
    the other is the follower; if the two overlap longitudinally the TTC is 0.
    """
    ego_s = np.asarray(ego_s, dtype=float)
    oth_s = np.asarray(oth_s, dtype=float)
    gap_ahead = oth_s - oth_len - ego_s
    gap_behind = ego_s - ego_len - oth_s
    ahead = gap_ahead > 0
    # Other ahead: gap(t) = gap_ahead + x_o - x_e; behind: gap_behind - (x_o - x_e).
    gap = np.where(ahead, gap_ahead, np.maximum(gap_behind, 0.0))
    sign = np.where(ahead, 1.0, -1.0)
    return _relative_ttc(gap, sign, speed_profile(ego_v, ego_a, ego_vt), speed_profile(oth_v, oth_a, oth_vt), horizon)
