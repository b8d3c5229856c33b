"""A new policy, experiment method or executor is one registration in a public registry: every
list of choices (make_policy, the ablation's specs and labels) then has it (the CLI's choices and
help: tests/cli/test_registries.py)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pytest

from agents.evaluate import evaluate
from agents.executors import EXECUTORS, ExecutorEntry, make_executor
from agents.experiment import ablation_specs
from agents.methods import METHODS, Method, method_labels, method_order, paper_methods
from agents.reference import POLICIES, PolicyEntry, make_policy, policy_usage
from tests.helpers import tiny_scenario_dict
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.registry import UnknownName
from ttc_sumo.road.scenario import scenario_from_dict
from ttc_sumo.state.actions import Action


class ToyPolicy:
    """Every AV keeps its lane and speed but the first ``lane_changers`` (the argument), which go left."""

    av_driver: Literal["policy", "sumo"] = "policy"

    def __init__(self, lane_changers: str = "0") -> None:
        self.lane_changers = int(lane_changers)
        self.name = f"toy:{lane_changers}"
        self.calls = 0

    def reset(self, seed: int | None) -> None:
        self.calls = 0

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        self.calls += 1
        agents = sorted(observations)
        return {a: int(Action.LANE_LEFT if i < self.lane_changers else Action.IDLE) for i, a in enumerate(agents)}


@dataclass
class ToyExecutor:
    """Runs every spec in this process, in order."""

    tag: str = ""

    def map(self, fn, specs):
        return [fn(s) for s in specs]


@pytest.fixture
def toys() -> Iterator[None]:
    """A toy policy, a toy method and a toy executor, registered for one test only."""
    POLICIES.register("toy", PolicyEntry("toy", "a test's policy", ToyPolicy, arg="N"))
    METHODS.register("toy", Method("toy", EnvConfig(obs="ttc_goal", safety="scs-brake"), "PPO, toy", paper=True))
    EXECUTORS.register("toy", ExecutorEntry("toy", "a test's executor", ToyExecutor))
    try:
        yield
    finally:
        POLICIES.unregister("toy")
        METHODS.unregister("toy")
        EXECUTORS.unregister("toy")


def test_the_shipped_choices():
    assert POLICIES.names() == ("idle", "random", "sumo", "ppo")
    assert policy_usage() == "idle | random | sumo | ppo:PATH"
    assert paper_methods() == ("kinematic", "ttc", "ttc_scs")
    assert method_labels()["ttc_scs"] == "PPO, TTC + SCS (proposed)"
    assert METHODS.get("ttc_goal_shield").env == EnvConfig(obs="ttc_goal", safety="shield")
    assert EXECUTORS.names() == ("local", "ray")
    with pytest.raises(UnknownName, match=r"unknown policy 'ppo'; choose one of idle, random, sumo or ppo:PATH"):
        make_policy("ppo")  # it takes a path
    with pytest.raises(UnknownName, match="unknown policy 'idle:3'"):
        make_policy("idle:3")  # it takes none


@pytest.mark.sumo
def test_a_registered_policy_runs_an_episode(toys):
    assert policy_usage() == "idle | random | sumo | ppo:PATH | toy:N"
    policy = make_policy("toy:1")
    assert isinstance(policy, ToyPolicy) and policy.lane_changers == 1
    ev = evaluate(scenario_from_dict(tiny_scenario_dict()), policy, EnvConfig(obs="ttc"), episodes=1, seed=4)
    assert ev.policy == "toy:1" and len(ev.episodes) == 1 and policy.calls > 0
    assert ev.mean["arrivals"] + ev.mean["collisions"] + ev.mean["missed"] + ev.mean["timeouts"] == 2
    by_name = evaluate(scenario_from_dict(tiny_scenario_dict()), "toy:1", EnvConfig(obs="ttc"), episodes=1, seed=4)
    assert by_name.episodes == ev.episodes  # made by name, the same policy


def test_a_registered_method_is_an_ablation_method(toys):
    assert paper_methods() == ("kinematic", "ttc", "ttc_scs", "toy")
    assert method_labels()["toy"] == "PPO, toy"
    assert sorted(["toy", "zzz", "ttc", "kinematic"], key=method_order) == ["kinematic", "ttc", "toy", "zzz"]
    [spec] = ablation_specs("simple", 1, Path("runs"), methods=("toy",))
    assert spec.name == "simple/toy/seed_0" and spec.config.env == EnvConfig(obs="ttc_goal", safety="scs-brake")
    assert [s.name for s in ablation_specs("simple", 1, Path("runs"))][-1] == "simple/toy/seed_0"


def test_a_method_s_budget_multiplies_the_run_s_timesteps():
    [base, long] = ablation_specs(
        "simple", 1, Path("runs"), methods=("ttc_goal_yield_limit", "ttc_goal_yield_limit_long")
    )
    assert (base.config.timesteps, long.config.timesteps) == (300_000, 600_000)
    [short] = ablation_specs("simple", 1, Path("runs"), 2048, methods=("ttc_goal_yield_limit_long",))
    assert short.config.timesteps == 4096
    with pytest.raises(ValueError, match="method 'x': budget must be a whole multiple >= 1, got 0"):
        Method("x", EnvConfig(), "x", budget=0)


def test_a_registered_executor_is_an_executor(toys):
    executor = make_executor("toy", tag="t")
    assert isinstance(executor, ToyExecutor) and executor.map(str, [1, 2]) == ["1", "2"]


def test_unregistered_toys_are_gone():
    for registry in (POLICIES, METHODS, EXECUTORS):
        assert "toy" not in registry
    with pytest.raises(UnknownName):
        make_policy("toy:1")
