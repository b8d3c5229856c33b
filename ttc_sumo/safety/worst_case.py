"""The worst-case model the fail-safe shield (:mod:`ttc_sumo.safety.shield`) keeps its invariant
against, and what the env enforces so that SUMO, as run, stays inside it.

Per vehicle, the hardest braking it may ever do (``worst_decel``, m/s^2):

* a **background vehicle** (SUMO's Krauss or IDM): its vType ``emergencyDecel``. SUMO's models
  plan within ``decel`` but brake harder, up to ``emergencyDecel`` and never beyond, when their own
  situation demands it (a car merged in front, a too-short start gap, a speed limit); measured:
  up to 5.4 m/s^2 on the shipped scenarios, up to the bound under the stress variants. Assumed.
* an **AV**: its ``decel``, also after it is handed to SUMO (arrived, or missed the exit): under
  the shield the env sets each AV's ``emergencyDecel`` to its ``decel`` (SUMO then never brakes it
  harder, e.g. to the off-ramp's speed limit, where it braked AVs at up to 9 m/s^2), and while the
  policy drives it, SUMO's speed mode 6 keeps its braking within ``decel``. Enforced.
* a **static obstacle** never moves; neither does the end of the acceleration lane (a wall).

The AV's own guaranteed braking (its fail-safe) is its ``decel``: RSS's split between the
follower's guaranteed and the leader's maximal braking.

Lane changes of SUMO's drivers into an AV's lane must leave the AV its fail-safe gap. Enforced
at every SUMO step by the supervision (:mod:`ttc_sumo.safety.supervision`): a vehicle SUMO drives
that is ahead in a lane next to an AV's, where its change would break that AV's fail-safe and
SUMO's own lane changer could make it, has its lane changes switched off for that step. The env
also gives each AV the car-following headway of :func:`lane_change_headway`, with which SUMO's
gap formula would grant the fail-safe gap to every follower; measured, LC2013 still cut in
closer (the follower's headway does not bound all its changes), so the guarantee rests on the
hold, not on the headway.
"""

from __future__ import annotations

#: SUMO's tau (s) of the background vehicles (our vTypes do not set it).
SUMO_TAU = 1.0


def worst_braking(decel: float, emergency_decel: float, bounded: bool) -> float:
    """The hardest braking of a vehicle with this ``decel`` and ``emergencyDecel``: ``decel`` if
    the env ``bounded`` it there, else SUMO's bound (the larger of the two: SUMO brakes at
    ``decel`` at least)."""
    return decel if bounded else max(decel, emergency_decel)


def lane_change_headway(
    speed: float, decel: float, min_gap: float, cutter: tuple[float, float, float], dt: float, margin: float
) -> float:
    """A tau (s) for an AV driving at most ``speed`` with which SUMO's lane changer leaves it the
    gap its fail-safe needs behind any vehicle that cuts in front of it (``cutter``: that vehicle's
    top speed, decel and worst braking).

    SUMO changes a vehicle in front of a follower only where the gap minus the follower's
    ``minGap`` is at least ``max(0, brakeGap(v, decel, tau) - brakeGap(v_l, max(decel, decel_l)))``
    (``MSCFModel::getSecureGap``, its own decel for the cutter's braking); the fail-safe needs
    ``max(0, brakeGap(v, decel) - brakeGap(v_l, worst_l)) + margin``. The smallest tau (at least
    SUMO's 1 s) that covers every pair of speeds on a 0.25 m/s grid."""
    from ttc_sumo.kernels.failsafe import brake_gap

    top, cutter_decel, cutter_worst = cutter
    tau = SUMO_TAU
    grid = [0.25 * k for k in range(1, int(max(speed, top) / 0.25) + 1)]
    for v in (x for x in grid if x <= speed):
        for vl in (x for x in grid if x <= top):
            need = max(0.0, brake_gap(v, decel, dt, 0.0) - brake_gap(vl, cutter_worst, dt, 0.0)) + margin
            if need > min_gap:  # SUMO grants min_gap + max(0, brakeGap(v, decel, tau) - brakeGap(v_l, ...))
                rest = need - min_gap - brake_gap(v, decel, dt, 0.0) + brake_gap(vl, max(decel, cutter_decel), dt, 0.0)
                tau = max(tau, rest / v)
    return tau
