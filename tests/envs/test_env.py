"""Episode semantics on the real SUMO: collisions, the barrier, the exit, determinism."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import blocked_obstacle_case, tiny_scenario_dict
from ttc_sumo.envs.infos import NOT_REPLACED, OUTCOMES
from ttc_sumo.sim.simulation import SimulationError
from ttc_sumo.state.actions import BRAKE, Action

pytestmark = pytest.mark.sumo


def _with_sumo_lanes(env, infos):
    """The infos with each AV's SUMO lane id (``sumo_lane``: not in infos, which hold numbers only)."""
    v = env.vehicle_states()
    lanes = dict(zip(v["ids"], v["lane"], strict=True))
    return {a: {**info, "sumo_lane": lanes.get(a, "")} for a, info in infos.items()}


def run(env, choose, seed=0, options=None, max_steps=200):
    """Run one episode; ``choose(agent, info) -> action`` (``info`` with ``sumo_lane``). Returns
    (infos per step, final metrics)."""
    obs, infos = env.reset(seed=seed, options=options)
    infos = _with_sumo_lanes(env, infos)
    history = []
    last = {}
    for _ in range(max_steps):
        if not env.agents:
            break
        actions = {a: int(choose(a, infos[a])) for a in env.agents}
        obs, rewards, terms, truncs, step_infos = env.step(actions)
        history.append((actions, rewards, step_infos))
        last.update(step_infos)
        infos = _with_sumo_lanes(env, {a: step_infos[a] for a in env.agents})
    return history, next(iter(history[-1][2].values()))["episode_metrics"], last


def test_forced_faster_into_slow_leader_collides_and_counts_both(make_env):
    sc = tiny_scenario_dict(
        autonomous={"main": 2, "ramp": 0, "target_speeds": [5.0, 30.0]},
        environmental={"main": 0, "ramp": 0},
    )
    env = make_env(sc)
    placements = [
        {"kind": "av", "origin": "main", "lane": 0, "pos": 60.0, "speed": 5.0},  # av_0: slow leader
        {"kind": "av", "origin": "main", "lane": 0, "pos": 20.0, "speed": 30.0},  # av_1: fast follower
    ]
    choose = {"av_0": Action.IDLE, "av_1": Action.FASTER}
    history, metrics, last = run(env, lambda a, i: choose[a], options={"placements": placements})
    assert metrics["collisions"] == 2
    assert last["av_0"]["outcome"] == last["av_1"]["outcome"] == OUTCOMES.index("crashed")
    assert last["av_1"]["reward_terms"]["collision"] == pytest.approx(-10.0)
    assert len(history) <= 3  # 40 m closing at 25 m/s: contact within the second decision
    assert not {"av_0", "av_1"} & set(env.sim.vehicle_ids())  # both removed from SUMO


def test_with_sumo_safety_on_the_same_situation_does_not_collide(make_env):
    sc = tiny_scenario_dict(
        autonomous={"main": 2, "ramp": 0, "target_speeds": [5.0, 30.0]},
        environmental={"main": 0, "ramp": 0},
    )
    env = make_env(sc, av_driver="sumo")
    placements = [
        {"kind": "av", "origin": "main", "lane": 0, "pos": 60.0, "speed": 5.0},
        {"kind": "av", "origin": "main", "lane": 0, "pos": 20.0, "speed": 30.0},
    ]
    _, metrics, _ = run(env, lambda a, i: Action.IDLE, options={"placements": placements})
    assert metrics["collisions"] == 0
    assert metrics["arrivals"] == 2  # SUMO's LC2013 takes the exit on its own


def test_ramp_av_that_never_changes_lane_hits_the_barrier(make_env):
    sc = tiny_scenario_dict(autonomous={"main": 0, "ramp": 1}, environmental={"main": 0, "ramp": 0})
    env = make_env(sc)
    placements = [{"kind": "av", "origin": "ramp", "lane": 0, "pos": 10.0, "speed": 20.0}]
    _, metrics, last = run(env, lambda a, i: Action.IDLE, options={"placements": placements})
    assert metrics["collisions"] == 1 and metrics["barrier"] == 1
    info = last["av_0"]
    assert OUTCOMES[info["outcome"]] == "crashed"
    assert metrics["sim_time"] < 15  # crashed when reaching the lane end, not frozen until the time limit


def _exit_taker(agent, info):
    lane = info["sumo_lane"]
    if lane.startswith("accel_0"):
        return Action.LANE_LEFT  # merge
    if lane.startswith("decel_") and not lane.endswith("_0"):
        return Action.LANE_RIGHT  # take the deceleration lane
    return Action.IDLE


def test_av_steered_onto_the_deceleration_lane_arrives(make_env):
    sc = tiny_scenario_dict(autonomous={"main": 1, "ramp": 1}, environmental={"main": 0, "ramp": 0})
    env = make_env(sc)
    placements = [
        {"kind": "av", "origin": "main", "lane": 1, "pos": 30.0, "speed": 25.0},
        {"kind": "av", "origin": "ramp", "lane": 0, "pos": 10.0, "speed": 20.0},
    ]
    _, metrics, last = run(env, _exit_taker, options={"placements": placements})
    assert metrics["arrivals"] == 2 and metrics["collisions"] == 0 and metrics["missed"] == 0
    assert last["av_0"]["reward_terms"]["arrival"] == pytest.approx(10.0)
    assert all(OUTCOMES[last[a]["outcome"]] == "arrived" for a in ("av_0", "av_1"))


def test_av_staying_in_a_main_lane_is_missed_and_drives_on(make_env):
    sc = tiny_scenario_dict(autonomous={"main": 1, "ramp": 0}, environmental={"main": 0, "ramp": 0})
    env = make_env(sc)
    placements = [{"kind": "av", "origin": "main", "lane": 0, "pos": 30.0, "speed": 25.0}]
    _, metrics, last = run(env, lambda a, i: Action.IDLE, options={"placements": placements})
    assert metrics["missed"] == 1 and metrics["arrivals"] == 0 and metrics["collisions"] == 0
    # SUMO drives it on downstream instead of leaving it stuck at the lane end
    sim = env.sim
    for _ in range(30):
        sim.step()
        if "av_0" not in sim.vehicle_ids():
            break
        lanes, pos, speed = sim.read_lanes(["av_0"])
        assert speed[0] > 1.0, f"missed AV stands still on {lanes[0]}"
    assert "av_0" not in sim.vehicle_ids()  # reached the end of downstream and left


def test_av_leaving_the_exit_lane_at_its_end_is_missed_and_changes_before_sumo_takes_it(make_env):
    # av_0 takes the deceleration lane, then leaves it again 20-30 m before its end (80 m) at
    # 25 m/s: missed. It must be handed to SUMO in the main lane its change reached: given to
    # SUMO still in the exit lane (its route no longer continuing there), SUMO had to find the
    # gap itself and stopped it dead at the lane end, where av_1 behind it crashed (hard seed
    # 20000011 of a trained shield policy).
    # av_1 follows 30 m behind in the main lane av_0 changes into: SUMO's own (safe) change
    # waits for a larger gap, av_0's policy change (lane-change mode 0) does not.
    sc = tiny_scenario_dict(autonomous={"main": 2, "ramp": 0}, environmental={"main": 0, "ramp": 0})
    env = make_env(sc)
    placements = [
        {"kind": "av", "origin": "main", "lane": 0, "pos": 60.0, "speed": 25.0},
        {"kind": "av", "origin": "main", "lane": 0, "pos": 30.0, "speed": 25.0},
    ]

    def choose(agent, info):
        if agent == "av_1":
            return Action.IDLE
        if info["sumo_lane"] == "decel_0" and env.sim.read_lanes(["av_0"])[1][0] > 45.0:
            return Action.LANE_LEFT
        return _exit_taker(agent, info)

    history, metrics, last = run(env, choose, options={"placements": placements})
    left = [
        i for i, (_, _, infos) in enumerate(history) if infos.get("av_0", {}).get("outcome") == OUTCOMES.index("missed")
    ]
    assert left and history[left[0]][0]["av_0"] == Action.LANE_LEFT
    assert last["av_0"]["lane"] != 0  # not in the exit lane (road lane 0): its change happened before SUMO took it
    assert metrics["missed"] == 2 and metrics["collisions"] == 0


def _episode_trace(env, seed):
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    trace = [[round(float(infos[a]["position"]), 6) for a in sorted(infos)]]
    while env.agents:
        actions = {a: int(rng.integers(5)) for a in sorted(env.agents)}
        obs, rewards, terms, truncs, infos = env.step(actions)
        trace.append([sorted(actions.items()), sorted((a, round(r, 6)) for a, r in rewards.items())])
    return trace, next(iter(infos.values()))["episode_metrics"]


def test_same_seed_same_episode_and_different_seed_differs(make_env):
    env = make_env("simple")
    t1, m1 = _episode_trace(env, 7)
    t2, m2 = _episode_trace(env, 7)
    t3, _ = _episode_trace(env, 8)
    assert t1 == t2 and m1 == m2
    assert t1[0] != t3[0]  # start positions differ


def test_same_seed_same_episode_across_processes(make_env):
    env = make_env("simple")
    trace, metrics = _episode_trace(env, 11)
    code = (
        "import json; from ttc_sumo import RampMergeEnv; from tests.envs.test_env import _episode_trace;"
        "env = RampMergeEnv('simple'); t, m = _episode_trace(env, 11); env.close();"
        "print(json.dumps([t, m]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    other = json.loads(out.stdout.strip().splitlines()[-1])
    assert json.loads(json.dumps([trace, metrics])) == other


def test_a_second_libsumo_env_takes_sumo_over_and_the_first_refuses_to_step_until_reset(make_env):
    # sumo_backend="auto" (default) would run the second on TraCI instead: tests/envs/test_backends.py
    first = make_env("simple", sumo_backend="libsumo")
    first.reset(seed=0)
    second = make_env("simple", sumo_backend="libsumo")
    second.reset(seed=0)  # takes SUMO over
    with pytest.raises(SimulationError, match="reset\\(\\) this environment"):
        first.step({})
    assert second.agents and second.step({})[0]  # the second is untouched and runs
    t1, m1 = _episode_trace(first, 7)  # a reset takes it back: the same episode as ever
    with pytest.raises(SimulationError, match="another environment"):
        second.step({})
    t2, m2 = _episode_trace(second, 7)
    assert t1 == t2 and m1 == m2
    first.close()
    first.close()  # idempotent, and it leaves the other's SUMO alone
    assert second.reset(seed=1)[0]


def test_episode_truncates_at_time_limit(make_env):
    sc = tiny_scenario_dict(time_limit=3.0, autonomous={"main": 1, "ramp": 0}, environmental={"main": 0, "ramp": 0})
    env = make_env(sc)
    history, metrics, last = run(env, lambda a, i: Action.IDLE)
    assert len(history) == 3 and metrics["timeouts"] == 1
    assert OUTCOMES[last["av_0"]["outcome"]] == "timeout"


def test_invalid_action_names_the_agent(make_env):
    env = make_env("simple")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="av_2"):
        env.step({"av_2": 7})


def test_reward_terms_add_up_and_lane_change_is_penalised(make_env):
    env = make_env("simple")
    env.reset(seed=3)
    _, rewards, _, _, infos = env.step({a: Action.LANE_LEFT for a in env.agents})
    for a, r in rewards.items():
        assert r == pytest.approx(sum(infos[a]["reward_terms"].values()))
    changed = [a for a in infos if infos[a]["reward_terms"]["lane_change"] < 0]
    assert changed, "some AV on a right lane must have changed left"


def test_idm_background_traffic_is_selectable(make_env):
    sc = tiny_scenario_dict(environmental={"main": 3, "ramp": 0, "model": "idm"})
    env = make_env(sc)
    routes = (env._tmp / "traffic.rou.xml").read_text()
    assert 'carFollowModel="IDM"' in routes and 'laneChangeModel="LC2013"' in routes
    _, metrics, _ = run(env, _exit_taker)
    assert metrics["steps"] > 0


def test_background_lane_change_parameters_reach_sumo(make_env):
    import libsumo

    default = make_env(tiny_scenario_dict())
    default.reset(seed=1)
    assert "lcCooperative" not in (default._tmp / "traffic.rou.xml").read_text()
    assert float(libsumo.vehicle.getParameter("env_0", "laneChangeModel.lcCooperative")) == 1.0
    default.close()
    lc = {"cooperative": 0.0, "cooperative_speed": 0.25, "assertive": 3.0}
    env = make_env(tiny_scenario_dict(environmental={"main": 2, "ramp": 0, "lane_change": lc}))
    env.reset(seed=1)
    got = {k: float(libsumo.vehicle.getParameter("env_0", f"laneChangeModel.{k}"))
           for k in ("lcCooperative", "lcCooperativeSpeed", "lcAssertive")}  # fmt: skip
    assert got == {"lcCooperative": 0.0, "lcCooperativeSpeed": 0.25, "lcAssertive": 3.0}
    assert float(libsumo.vehicle.getParameter("av_0", "laneChangeModel.lcAssertive")) == 1.0  # AVs keep theirs


def test_scs_records_replacements_in_infos_and_metrics(make_env):
    env = make_env("hard", obs="ttc", safety="scs")
    rng = np.random.default_rng(0)
    env.reset(seed=1)
    seen = 0
    while env.agents:
        _, _, _, _, infos = env.step({a: int(rng.integers(5)) for a in env.agents})
        for info in infos.values():
            rec = info["scs"]
            assert set(rec) == set(NOT_REPLACED)  # the same fields in every step
            if rec["replaced"]:
                seen += 1
                assert rec["chosen"] == info["executed_action"] != rec["proposed"] == info["proposed_action"]
                assert rec["ttc_after"] >= rec["ttc_before"]
    assert seen > 0 and next(iter(infos.values()))["episode_metrics"]["interventions"] == seen


def test_scs_brake_stops_an_av_that_the_paper_scs_cannot_save(make_env):
    # blocked_obstacle_case: av_0 at 20 m/s toward a stopped car, av_1 beside it. The paper's
    # SCS has nothing slower than 20 m/s: av_0 crashes. With scs_brake it stops short.
    sc, placements = blocked_obstacle_case()
    outcomes = {}
    for brake in (False, True):
        env = make_env(sc, obs="ttc", safety="scs-brake" if brake else "scs", ttc_threshold=5.0)
        history, metrics, last = run(env, lambda a, i: Action.IDLE, options={"placements": placements})
        executed = [info["executed_action"] for _, _, infos in history for a, info in infos.items() if a == "av_0"]
        outcomes[brake] = (OUTCOMES[last["av_0"]["outcome"]], executed, metrics)
        env.close()
    outcome, executed, _ = outcomes[False]
    assert outcome == "crashed" and BRAKE not in executed
    outcome, executed, metrics = outcomes[True]
    assert outcome != "crashed" and metrics["collisions"] == 0
    assert BRAKE in executed and metrics["interventions"] >= executed.count(BRAKE)


def test_before_reset_the_env_has_an_empty_snapshot_and_fixed_spaces(make_env):
    env = make_env("simple", obs="ttc")
    assert len(env.snapshot()) == 0 and env.vehicle_states()["ids"] == []
    assert env.observation_space("av_0") is env.observation_space("av_1")  # built once
    assert env.config.obs == "ttc" and env.config.safety == "none"


def _world(env, seeds):
    """Every vehicle's state at every decision of the episodes ``seeds`` (random actions)."""
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        env.reset(seed=seed)
        episode = [env.vehicle_states()]
        while env.agents:
            env.step({a: int(rng.integers(5)) for a in sorted(env.agents)})
            episode.append(env.vehicle_states())
        out.append((episode, env.metrics.as_dict()))
    return out


def test_fast_reset_starts_every_episode_like_a_reload_and_the_first_one_is_identical(make_env):
    seeds = [3, 4, 5]
    reload = make_env("hard")
    slow = _world(reload, seeds)
    reload.close()
    fast = _world(make_env("hard", reset="fast"), seeds)
    assert fast[0] == slow[0]  # the first episode: SUMO was started with that episode's seed
    for (f, _), (s, _) in zip(fast, slow, strict=True):
        assert f[0] == s[0]  # every start state: positions and speeds from the seed
    # later episodes: SUMO's dawdling streams went on, so the background traffic differs
    assert any(f != s for (f, _), (s, _) in zip(fast[1:], slow[1:], strict=True))


def test_fast_reset_sequence_is_the_same_in_any_process(make_env):
    env = make_env("simple", reset="fast")
    here = json.loads(json.dumps(_world(env, [7, 8, 9])))
    env.close()
    code = (
        "import json; from ttc_sumo import RampMergeEnv; from tests.envs.test_env import _world;"
        "env = RampMergeEnv('simple', reset='fast'); print(json.dumps(_world(env, [7, 8, 9]))); env.close()"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == here


def test_fast_reset_leaves_nothing_of_the_last_episode(make_env):
    # an episode with a crash, an arrival and a rerouted (missed) AV that SUMO drives on
    env = make_env("hard", reset="fast")
    world = _world(env, [20000011, 1, 2])
    expected = {f"av_{i}" for i in range(8)} | {f"env_{i}" for i in range(8)} | {"obstacle_0"}
    for episode, metrics in world:
        assert set(episode[0]["ids"]) == expected
        assert metrics["steps"] == len(episode) - 1
        assert metrics["sim_time"] == pytest.approx(metrics["steps"] * 1.0)  # the clock restarts per episode
    assert any(m["collisions"] or m["missed"] for _, m in world)  # something was left to clean up


def test_fast_reset_reloads_when_sumo_writes_per_episode_outputs(make_env, tmp_path):
    sc = tiny_scenario_dict(autonomous={"main": 1, "ramp": 0}, environmental={"main": 1, "ramp": 0})
    env = make_env(sc, reset="fast", sumo_output=tmp_path)
    for seed in (0, 1):
        run(env, lambda a, i: Action.IDLE, seed=seed)
    env.close()  # SUMO writes the last files when it closes
    for k in (0, 1):
        assert (tmp_path / f"episode_{k}" / "tripinfo.xml").stat().st_size > 0


def test_the_json_of_a_run_names_its_reset_mode(tmp_path):
    from ttc_sumo_cli.main import main

    out = tmp_path / "m.json"
    assert main(["run", "--scenario", "simple", "--episodes", "2", "--reset", "fast", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["reset"] == "fast"


def test_unknown_reset_mode_is_refused(make_env):
    with pytest.raises(ValueError, match="reset"):
        make_env("simple", reset="quick")


def test_a_fast_reset_episode_after_the_first_cannot_be_traced(make_env, tmp_path):
    from ttc_sumo.envs.trace import TraceWriter

    env = make_env("simple", reset="fast")
    env.reset(seed=0)
    TraceWriter(tmp_path / "first.jsonl", env, 0, "idle").close(None)  # the first episode: fine
    env.reset(seed=1)
    with pytest.raises(ValueError, match="reset='reload'"):
        TraceWriter(tmp_path / "second.jsonl", env, 1, "idle")
