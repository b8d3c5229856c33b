"""Pure TTC math: Eq. 2 and the piecewise-quadratic longitudinal TTC."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ttc_reference.ttc import gap_ttc, pair_ttc, speed_profile, ttc_vector, uniform_gap_ttc

INF = math.inf


def uniform(gap, v_f, v_l, **kw):
    return float(gap_ttc(gap, v_f, 0.0, v_f, v_l, 0.0, v_l, **kw))


# --- constant speeds -----------------------------------------------------------------


def test_closing_uniform():
    # 20 m gap, 30 vs 20 m/s -> 20 / 10 = 2 s
    assert uniform(20.0, 30.0, 20.0) == pytest.approx(2.0)


def test_opening_and_equal_speeds_never_collide():
    assert uniform(20.0, 20.0, 30.0) == INF
    assert uniform(20.0, 25.0, 25.0) == INF


def test_stopped_obstacle():
    # 50 m to a standing obstacle at 25 m/s -> 2 s
    assert uniform(50.0, 25.0, 0.0) == pytest.approx(2.0)


def test_gap_already_closed_is_zero():
    assert uniform(0.0, 10.0, 30.0) == 0.0
    assert uniform(-1.0, 10.0, 30.0) == 0.0


def test_uniform_equals_gap_over_speed_difference():
    rng = np.random.default_rng(0)
    gap = rng.uniform(0.1, 100, 500)
    vf, vl = rng.uniform(0, 35, 500), rng.uniform(0, 35, 500)
    ours = gap_ttc(gap, vf, 0.0, vf, vl, 0.0, vl)
    expected = np.where(vf > vl, gap / np.where(vf > vl, vf - vl, 1.0), np.inf)
    np.testing.assert_allclose(ours, expected, rtol=1e-12)
    np.testing.assert_allclose(uniform_gap_ttc(gap, vf, vl), expected, rtol=1e-12)


# --- accelerations -------------------------------------------------------------------


def test_acceleration_catches_up():
    # equal speeds 20, follower +2 m/s^2 toward 30 (reached at t = 5 s):
    # gap(t) = 10 - t^2 -> t = sqrt(10) = 3.1623 (< 5, still accelerating)
    assert float(gap_ttc(10.0, 20.0, 2.0, 30.0, 20.0, 0.0, 20.0)) == pytest.approx(math.sqrt(10.0))


def test_speed_clamps_at_target_speed():
    # follower 20 -> 24 at +2 (t = 2 s, 44 m travelled vs leader's 40): gap(2) = 46,
    # then 4 m/s closing -> 2 + 46 / 4 = 13.5 s (without the clamp: sqrt(50) = 7.07 s)
    assert float(gap_ttc(50.0, 20.0, 2.0, 24.0, 20.0, 0.0, 20.0)) == pytest.approx(13.5)


def test_speed_clamps_at_zero():
    # leader 10 m/s brakes at 5 m/s^2 and stops at t = 2 s after 10 m; follower 5 m/s,
    # gap 20: gap(t) = 20 + 5 t - 2.5 t^2 on [0, 2] -> 20 at t = 2, then 30 - 5 t -> 6 s.
    # (If the leader kept "braking" into reverse: t^2 - 2 t - 8 = 0 -> 4 s.)
    assert float(gap_ttc(20.0, 5.0, 0.0, 5.0, 10.0, -5.0, 0.0)) == pytest.approx(6.0)
    # a negative target speed is clamped to 0 as well
    assert float(gap_ttc(20.0, 5.0, 0.0, 5.0, 10.0, -5.0, -3.0)) == pytest.approx(6.0)


def test_leader_accelerating_away_still_hit():
    # follower 30 uniform, leader 20 +2 toward 40: gap = 10 - 10 t + t^2 -> 5 - sqrt(15)
    assert float(gap_ttc(10.0, 30.0, 0.0, 30.0, 20.0, 2.0, 40.0)) == pytest.approx(5 - math.sqrt(15))


def test_braking_follower():
    # follower 20 -> 10 at -5 (reached at 2 s), leader 10: gap(t) = g - 10 t + 2.5 t^2 on [0, 2]
    # g = 8: t^2 - 4 t + 3.2 = 0 -> t = 2 - sqrt(0.8) = 1.1056 s
    assert float(gap_ttc(8.0, 20.0, -5.0, 10.0, 10.0, 0.0, 10.0)) == pytest.approx(2 - math.sqrt(0.8))
    # g = 12: the minimum gap(2) = 2 > 0, speeds equal afterwards -> never
    assert float(gap_ttc(12.0, 20.0, -5.0, 10.0, 10.0, 0.0, 10.0)) == INF


def test_target_on_wrong_side_holds_speed():
    # accel +3 but target 20 < 25: speed held at 25 -> 20 / (25 - 20) = 4 s
    assert float(gap_ttc(20.0, 25.0, 3.0, 20.0, 20.0, 0.0, 20.0)) == pytest.approx(4.0)
    v0, a, t_end, v_end = speed_profile(25.0, 3.0, 20.0)
    assert (float(a), float(t_end), float(v_end)) == (0.0, 0.0, 25.0)


def test_speed_profile():
    v0, a, t_end, v_end = speed_profile([20.0, 25.0, 10.0, 5.0], [2.0, -5.0, -5.0, 0.0], [30.0, 20.0, -4.0, 9.0])
    np.testing.assert_allclose(a, [2.0, -5.0, -5.0, 0.0])
    np.testing.assert_allclose(t_end, [5.0, 1.0, 2.0, 0.0])
    np.testing.assert_allclose(v_end, [30.0, 20.0, 0.0, 5.0])


def test_matches_fine_time_stepping():
    """Random profiles against a brute-force 1 ms simulation of both vehicles."""
    rng = np.random.default_rng(1)
    n = 300
    gap = rng.uniform(0.5, 60, n)
    vf, vl = rng.uniform(0, 30, n), rng.uniform(0, 30, n)
    af, al = rng.choice([-4.0, 0.0, 3.0], n), rng.choice([-4.0, 0.0, 3.0], n)
    vtf, vtl = rng.uniform(0, 35, n), rng.uniform(0, 35, n)
    horizon = 10.0
    ours = gap_ttc(gap, vf, af, vtf, vl, al, vtl, horizon=horizon)

    dt = 1e-3
    t = np.arange(0, horizon + dt, dt)

    def speed(v, a, vt):
        raw = v + a * t[:, None]
        up = np.minimum(raw, np.maximum(vt, v))
        down = np.maximum(raw, np.minimum(vt, v))
        held = np.where(a > 0, up, np.where(a < 0, down, v))
        return np.maximum(held, 0.0)

    def pos(v, a, vt):
        sp = speed(v, a, vt)
        return np.vstack([np.zeros(n), np.cumsum((sp[1:] + sp[:-1]) * 0.5 * dt, axis=0)])

    g = gap + pos(vl, al, vtl) - pos(vf, af, vtf)
    hit = g <= 0
    brute = np.where(hit.any(axis=0), t[np.argmax(hit, axis=0)], np.inf)
    finite = np.isfinite(brute)
    # only (near-)tangential contacts may be classified differently by the 1 ms grid
    assert np.mean(np.isfinite(ours) != finite) < 0.01
    both = finite & np.isfinite(ours)
    assert both.sum() > 50
    np.testing.assert_allclose(ours[both], brute[both], atol=2e-3)


# --- horizon, broadcasting, pairs ----------------------------------------------------


def test_horizon_cut_off():
    # 100 m at 5 m/s closing -> 20 s
    assert uniform(100.0, 25.0, 20.0) == pytest.approx(20.0)
    assert uniform(100.0, 25.0, 20.0, horizon=10.0) == INF
    assert uniform(100.0, 25.0, 20.0, horizon=20.0) == pytest.approx(20.0)  # inclusive


def test_broadcasting_shapes():
    gap = np.array([10.0, 20.0, 30.0, 40.0])[:, None]  # (4, 1)
    vf = np.array([20.0, 25.0, 30.0])[None, :]  # (1, 3)
    out = gap_ttc(gap, vf, 0.0, vf, 20.0, 0.0, 20.0)
    assert out.shape == (4, 3)
    assert out[1, 2] == pytest.approx(2.0)  # 20 / (30 - 20)
    assert np.isinf(out[:, 0]).all()
    assert gap_ttc(np.zeros((2, 5, 7)), 1.0, 0.0, 1.0, 0.0, 0.0, 0.0).shape == (2, 5, 7)


def test_follower_closing_on_ego_from_behind():
    # ego front at 100 (5 m long, rear 95) at 20 m/s; other front at 80 at 30 m/s:
    # gap = 95 - 80 = 15, closing 10 -> 1.5 s
    assert float(pair_ttc(100.0, 5.0, 20.0, 0.0, 20.0, 80.0, 5.0, 30.0, 0.0, 30.0)) == pytest.approx(1.5)
    # same geometry with the other ahead of the ego: other rear 125 - 5 = 120, gap 20,
    # ego 30 vs other 20 -> 2 s
    assert float(pair_ttc(100.0, 5.0, 30.0, 0.0, 30.0, 125.0, 5.0, 20.0, 0.0, 20.0)) == pytest.approx(2.0)
    # overlapping longitudinally -> 0
    assert float(pair_ttc(100.0, 5.0, 30.0, 0.0, 30.0, 103.0, 5.0, 30.0, 0.0, 30.0)) == 0.0


# --- Eq. 2 ---------------------------------------------------------------------------


def test_eq2_hand_numbers():
    # R = (30, 4), V = (-10, 0): R.V = -300, |R|^2 = 916 -> 916 / 300 = 3.0533 s
    r, v = np.array([30.0, 4.0]), np.array([-10.0, 0.0])
    assert float(ttc_vector(r, v)) == pytest.approx(916.0 / 300.0)
    # literal Eq. 2: |R| / (|V| cos<R,V>) with the sign of a closing pair flipped
    cos = r @ v / (np.linalg.norm(r) * np.linalg.norm(v))
    assert float(ttc_vector(r, v)) == pytest.approx(-np.linalg.norm(r) / (np.linalg.norm(v) * cos))
    # on a line it is the uniform gap TTC: R = (20, 0), V = (-10, 0) -> 2 s
    assert float(ttc_vector([20.0, 0.0], [-10.0, 0.0])) == pytest.approx(2.0)


def test_eq2_special_cases_and_shapes():
    r = np.array([[30.0, 0.0], [30.0, 0.0], [0.0, 10.0], [0.0, 0.0], [5.0, 5.0]])
    v = np.array([[10.0, 0.0], [0.0, 0.0], [5.0, 0.0], [3.0, 0.0], [-1.0, -1.0]])
    out = ttc_vector(r, v)
    assert out.shape == (5,)
    assert out[0] == INF  # opening
    assert out[1] == INF  # V = 0
    assert out[2] == INF  # perpendicular
    assert out[3] == 0.0  # R = 0
    assert out[4] == pytest.approx(5.0)  # |R|^2 = 50, R.V = -10
    assert ttc_vector(np.ones((4, 3, 2)), -np.ones((4, 3, 2))).shape == (4, 3)
