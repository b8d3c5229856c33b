"""The preemptive shield's action mask (``Shield.admissible``, ``info["action_mask"]``,
``ttc_goal_mask``) and the cheaper fallback (``--safety shield-least``): hand-worked cases and
real SUMO. Numbers as in tests/safety/test_shield.py (dt 0.1 s, decel 4.5, accel 2.6)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.safety.test_shield import FASTER, IDLE, LEFT, RIGHT, ROAD, SLOWER, car, shield
from tests.snapshots import make_snapshot
from ttc_sumo.safety.shield import Shield
from ttc_sumo.state.actions import BRAKE, N_ACTIONS


def test_the_mask_of_the_hand_worked_cases():
    # test_decision_plan_against_a_slower_leader: IDLE admissible, FASTER not; SLOWER (already
    # at the lowest target) is IDLE. Lane 2 is free (LEFT), lane 0 has no adjacent range at s 100.
    snap = make_snapshot(car(s=100.0, lane=1, speed=20.0, av=True, ti=0), car(s=123.1, lane=1, speed=19.0))
    mask = shield().admissible(snap, ROAD, np.array([0]))
    assert mask.shape == (1, N_ACTIONS) and mask.dtype == bool
    assert mask[0, IDLE] and mask[0, SLOWER] and not mask[0, FASTER]
    # 1 m behind a car at the same speed, cars beside it: nothing admissible (the fallback case)
    boxed = make_snapshot(
        car(s=100.0, lane=1, speed=20.0, av=True, ti=0),
        car(s=106.0, lane=1, speed=20.0),
        car(s=101.0, lane=2, speed=20.0),
    )
    assert not shield().admissible(boxed, ROAD, np.array([0])).any()


def test_an_unheard_av_beside_counts_in_the_target_lane():
    # Two AVs side by side (lanes 1 and 2, 20 m/s): each alone could change into the other's
    # lane only where the other is not; whatever the other does, a change toward it is out,
    # and keeping the lane stays in (its own shield keeps the other out of it).
    snap = make_snapshot(
        car(s=100.0, lane=1, speed=20.0, av=True, ti=0), car(s=100.0, lane=2, speed=20.0, av=True, ti=0)
    )
    mask = shield().admissible(snap, ROAD, np.array([0, 1]))
    assert not mask[0, LEFT] and not mask[1, RIGHT]
    assert mask[0, IDLE] and mask[1, IDLE]
    # the mask of each AV is the same asked in any order
    assert (shield().admissible(snap, ROAD, np.array([1, 0])) == mask[::-1]).all()


def test_an_action_in_the_mask_is_kept_by_the_check():
    snap = make_snapshot(
        car(s=100.0, lane=1, speed=20.0, av=True, ti=0),
        car(s=160.0, lane=2, speed=25.0, av=True, ti=1),
        car(s=130.0, lane=1, speed=19.0),
    )
    sh = shield()
    mask = sh.admissible(snap, ROAD, np.array([0, 1]))
    for a0 in np.flatnonzero(mask[0]):
        for a1 in np.flatnonzero(mask[1]):
            res = sh.check(snap, ROAD, {0: int(a0), 1: int(a1)})
            assert res.executed == {0: int(a0), 1: int(a1)}, (a0, a1)


def test_the_least_fallback_keeps_the_lane_and_leaves_the_braking_to_the_supervision():
    boxed = make_snapshot(
        car(s=100.0, lane=1, speed=20.0, av=True, ti=0),
        car(s=106.0, lane=1, speed=20.0),
        car(s=101.0, lane=2, speed=20.0),
    )
    least = Shield(0.1, 10, margin=0.5, barrier_clearance=1.0, fallback="least")
    assert shield().check(boxed, ROAD, {0: IDLE}).executed == {0: BRAKE}
    res = least.check(boxed, ROAD, {0: FASTER})
    assert res.executed == {0: FASTER} and res.replacements[0].kind == "fallback"  # keeps its lane: kept
    assert least.check(boxed, ROAD, {0: LEFT}).executed == {0: IDLE}  # a lane change is not
    with pytest.raises(ValueError, match="fallback must be 'brake' or 'least', got 'stop'"):
        Shield(0.1, 10, fallback="stop")  # type: ignore[arg-type]


@pytest.mark.sumo
@pytest.mark.parametrize("safety", ["shield", "shield-least"])
def test_masks_on_real_sumo(make_env, safety):
    env = make_env("hard", obs="ttc_goal_mask", safety=safety)
    rng = np.random.default_rng(0)
    in_mask = replaced_in_mask = 0
    for seed in (1, 2):
        obs, infos = env.reset(seed=seed)
        while env.agents:
            masks = {a: infos[a]["action_mask"] for a in env.agents}
            for a in env.agents:
                assert masks[a].dtype == np.int8 and masks[a].shape == (N_ACTIONS,)
                assert np.array_equal(obs[a][-N_ACTIONS:], masks[a])  # the observation carries it
            # a masked policy: a random admissible action (any one if none is)
            acts = {
                a: int(rng.choice(np.flatnonzero(m) if m.any() else np.arange(N_ACTIONS))) for a, m in masks.items()
            }
            obs, _, _, _, infos = env.step(acts)
            for a, m in masks.items():
                if m.any():
                    in_mask += 1
                    replaced_in_mask += infos[a]["scs"]["replaced"]
        assert env.metrics.collisions == 0 and env.metrics.invariant_violations == 0
    assert in_mask > 100 and replaced_in_mask <= 0.05 * in_mask


@pytest.mark.sumo
def test_without_a_masking_layer_every_action_is_1(make_env):
    env = make_env("simple", obs="ttc_goal_mask", safety="scs")
    obs, infos = env.reset(seed=0)
    assert all((infos[a]["action_mask"] == 1).all() and (obs[a][-N_ACTIONS:] == 1).all() for a in env.agents)
