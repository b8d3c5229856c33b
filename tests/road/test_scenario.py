"""Scenario schema: shipped files load; malformed files are rejected naming the field."""

from __future__ import annotations

import pytest

from tests.helpers import tiny_scenario_dict
from ttc_sumo.road.scenario import ScenarioError, load_scenario, shipped_scenarios


def test_shipped_scenarios_load_with_paper_counts():
    assert {"simple", "hard", "single"} <= set(shipped_scenarios())
    simple, hard = load_scenario("simple"), load_scenario("hard")
    assert (simple.autonomous.total, simple.environmental.total) == (4, 6)
    assert (hard.autonomous.total, hard.environmental.total) == (8, 8)
    assert len(hard.obstacles) == 1 and not simple.obstacles
    assert simple.step_length == 0.1 and simple.decision_period == 1.0
    assert simple.steps_per_decision == 10


@pytest.mark.parametrize(
    ("change", "culprit"),
    [
        ({"autonomus": {"main": 1}}, "autonomus: unknown field"),
        ({"time_limit": "soon"}, "time_limit"),
        ({"network": {"main_length": -5}}, "network.main_length"),
        ({"network": {"ramp_lenght": 100}}, "network.ramp_lenght: unknown field"),
        ({"reward": {"collision": 3}}, "reward.collision"),
        ({"environmental": {"main": 40}}, "at most"),
        ({"autonomous": {"main": 0, "ramp": 0}}, "at least one AV"),
        ({"decision_period": 0.25, "step_length": 0.1}, "multiple of step_length"),
        ({"obstacles": [{"lane": 0, "position": 500}]}, "obstacles[0].position"),
        ({"obstacles": [{"lane": 3, "position": 50}]}, "obstacles.0.lane"),
        ({"environmental": {"model": "wiedemann"}}, "environmental.model"),
        ({"environmental": {"lane_change": {"cooperative": 1.5}}}, "environmental.lane_change.cooperative"),
        ({"environmental": {"lane_change": {"assertive": 0}}}, "environmental.lane_change.assertive"),
        ({"environmental": {"lane_change": {"lcAssertive": 2}}}, "lane_change.lcAssertive: unknown field"),
        ({"autonomous": {"main": 1, "target_speeds": [30, 20]}}, "strictly increasing"),
        ({"net_file": "no/such.net.xml"}, "net_file: file not found"),
    ],
)
def test_malformed_scenarios_name_the_field(write_scenario, change, culprit):
    path = write_scenario(tiny_scenario_dict(**change))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert culprit in str(err.value)
    assert str(path) in str(err.value)


def test_not_yaml_and_not_mapping(write_scenario):
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(write_scenario("name: [unclosed"))
    with pytest.raises(ScenarioError, match="must be a mapping"):
        load_scenario(write_scenario("- just\n- a list\n"))


def test_unknown_scenario_name_lists_shipped_ones():
    with pytest.raises(ScenarioError, match="simple"):
        load_scenario("no-such-scenario")


def test_a_key_given_twice_is_an_error(tmp_path):
    path = tmp_path / "dup.yaml"
    path.write_text("name: x\nautonomous: {main: 1}\ntime_limit: 10\ntime_limit: 20\n")
    with pytest.raises(ScenarioError, match=r"duplicate key 'time_limit' at line 4"):
        load_scenario(path)


def test_lane_change_spec_writes_only_the_given_fields():
    from ttc_sumo.road.scenario import LaneChangeSpec

    assert LaneChangeSpec().sumo_attributes() == {}
    spec = LaneChangeSpec(cooperative=0.0, assertive=2.5)
    assert spec.sumo_attributes() == {"lcCooperative": "0.0", "lcAssertive": "2.5"}
