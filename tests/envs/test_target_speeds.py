"""``EnvConfig.target_speeds``: the AVs' target speeds instead of the scenario's (the ``*_slow``
methods), on the real SUMO; the speed reward keeps the task's range."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.helpers import tiny_scenario_dict
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.road.scenario import scenario_from_dict
from ttc_sumo.state.actions import Action


def test_target_speeds_must_increase_and_fit_the_avs():
    with pytest.raises(ValueError, match="strictly increasing"):
        EnvConfig(target_speeds=(20.0, 10.0))
    sc = scenario_from_dict(tiny_scenario_dict())
    with pytest.raises(ValueError, match="exceeds vehicle.max_speed 40.0"):
        EnvConfig(target_speeds=(10.0, 50.0)).scenario_for(sc)
    assert EnvConfig().scenario_for(sc) is sc
    slow = EnvConfig(target_speeds=(10.0, 20.0, 30.0)).scenario_for(sc)
    assert slow.autonomous.target_speeds == (10.0, 20.0, 30.0) and sc.autonomous.target_speeds == (20.0, 25.0, 30.0)


@pytest.mark.sumo
def test_slower_reaches_the_lowest_target_and_the_speed_reward_keeps_the_tasks_range(make_env):
    sc = tiny_scenario_dict(autonomous={"main": 1, "ramp": 0}, environmental={"main": 0, "ramp": 0})
    env = make_env(sc, target_speeds=(10.0, 15.0, 20.0, 25.0, 30.0))
    assert list(env.road.target_speeds) == [10.0, 15.0, 20.0, 25.0, 30.0]
    env.reset(seed=0, options={"placements": [{"kind": "av", "origin": "main", "lane": 0, "pos": 20.0, "speed": 25.0}]})
    speeds, terms = [], []
    for _ in range(5):  # SLOWER each decision: 25 -> 20 -> 15 -> 10 m/s targets, at most 4.5 m/s^2
        _, _, _, _, infos = env.step({"av_0": Action.SLOWER})
        speeds.append(float(env.vehicle_states()["speed"][0]))
        terms.append(infos["av_0"]["reward_terms"]["speed"])
    assert speeds[-1] == pytest.approx(10.0, abs=0.1)  # below 20 m/s, the task's lowest target
    # the speed term scales between the task's 20 and 30 m/s (0.1 at 30), not the option's 10..30
    assert terms == pytest.approx([0.1 * min(max((v - 20.0) / 10.0, 0.0), 1.0) for v in speeds], abs=1e-4)
    assert terms[-1] == 0.0 and (speeds[0] <= 20.0 or terms[0] < 0.1 * (speeds[0] - 10.0) / 20.0)


@pytest.mark.sumo
def test_a_reward_speed_range_rescales_the_speed_term_to_the_faster_targets(make_env):
    sc = tiny_scenario_dict(
        autonomous={"main": 1, "ramp": 0},
        environmental={"main": 0, "ramp": 0},
        reward={"speed_range": [20.0, 33.33]},
        time_limit=60.0,
    )
    env = make_env(sc, target_speeds=(10.0, 15.0, 20.0, 25.0, 30.0, 33.33))
    env.reset(seed=0, options={"placements": [{"kind": "av", "origin": "main", "lane": 0, "pos": 5.0, "speed": 25.0}]})
    speeds, terms = [], []
    for _ in range(4):  # FASTER: 25 -> 30 -> 33.33 m/s targets, at most 2.6 m/s^2
        _, _, terms_done, _, infos = env.step({"av_0": Action.FASTER})
        if terms_done.get("av_0"):
            break
        speeds.append(float(env.vehicle_states()["speed"][0]))
        terms.append(infos["av_0"]["reward_terms"]["speed"])
    assert max(speeds) > 30.5  # past the task's top target
    # the term scales between 20 and 33.33 m/s: above 30 m/s it is still below its 0.1
    assert terms == pytest.approx([0.1 * min(max((v - 20.0) / 13.33, 0.0), 1.0) for v in speeds], abs=1e-4)
    with pytest.raises(ValueError, match="low < high"):
        scenario_from_dict(tiny_scenario_dict(reward={"speed_range": [30.0, 20.0]}))


@pytest.mark.sumo
def test_the_cli_names_target_speeds_that_do_not_fit():
    code = "import sys; from ttc_sumo_cli.main import main; sys.exit(main(sys.argv[1:]))"
    for speeds, says in ((["30", "20"], "strictly increasing"), (["10", "50"], "exceeds vehicle.max_speed 40.0")):
        proc = subprocess.run(
            [sys.executable, "-c", code, "run", "--target-speeds", *speeds, "--episodes", "1"],
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 2 and proc.stderr.startswith("ttc-sumo: error: --target-speeds"), proc.stderr
        assert says in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.sumo
def test_a_model_and_its_controller_carry_their_target_speeds_into_every_evaluation(tmp_path):
    import argparse

    from agents.controller import export_controller
    from agents.train import train
    from tests.helpers import tiny_train_config
    from ttc_sumo_cli.main import build_parser
    from ttc_sumo_cli.options import policy_env_options

    speeds = (10.0, 15.0, 20.0, 25.0, 30.0)
    cfg = tiny_train_config("single", env=EnvConfig(obs="ttc_goal", safety="shield-yield", target_speeds=speeds))
    train(cfg, tmp_path / "run", progress=False)
    ctl = export_controller(tmp_path / "run", tmp_path / "ctl.zip")
    for path in (tmp_path / "run", ctl):
        args: argparse.Namespace = build_parser().parse_args(["run", "--policy", f"ppo:{path}"])
        config = policy_env_options(args, args.policy)
        assert (config.target_speeds, config.safety) == (speeds, "shield-yield")
    from agents.stress import _policy_options  # the stress suite runs the model with its own set too

    assert _policy_options(f"ppo:{ctl}") == {"obs": "ttc_goal", "target_speeds": list(speeds)}
    # a flag given on top replaces the model's set
    args = build_parser().parse_args(["run", "--policy", f"ppo:{ctl}", "--target-speeds", "20", "30"])
    assert policy_env_options(args, args.policy).target_speeds == (20.0, 30.0)


@pytest.mark.sumo
def test_run_names_the_target_speeds_it_drives_with():
    code = "import sys; from ttc_sumo_cli.main import main; sys.exit(main(sys.argv[1:]))"
    base = [sys.executable, "-c", code, "run", "--scenario", "single", "--policy", "idle", "--episodes", "1"]
    slow = subprocess.run([*base, "--target-speeds", "10", "20", "30"], capture_output=True, text=True, check=True)
    plain = subprocess.run(base, capture_output=True, text=True, check=True)
    assert " target-speeds=10/20/30 seed=0" in slow.stdout.splitlines()[0]
    assert "target-speeds" not in plain.stdout.splitlines()[0]
