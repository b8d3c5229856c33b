"""Helpers of the tests: a tiny ramp-merge geometry, scenario and training-config builders."""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import pytest

TINY_NETWORK = {
    "upstream_length": 120.0,
    "ramp_length": 80.0,
    "accel_length": 60.0,
    "main_length": 100.0,
    "decel_length": 80.0,
    "offramp_length": 40.0,
    "downstream_length": 60.0,
}


def tiny_scenario_dict(**overrides: Any) -> dict[str, Any]:
    """A small, fast scenario on the tiny geometry; ``overrides`` replace top-level keys."""
    data: dict[str, Any] = {
        "name": "tiny",
        "network": dict(TINY_NETWORK),
        "autonomous": {"main": 1, "ramp": 1},
        "environmental": {"main": 2, "ramp": 0},
        "time_limit": 40.0,
    }
    data.update(overrides)
    return data


def tiny_train_config(scenario: str, **overrides: Any):
    """A training run of one tiny update (128 transitions) and one short evaluation."""
    from agents.train import TrainConfig

    fields: dict[str, Any] = dict(
        scenario=scenario,
        timesteps=256,
        n_steps=16,
        n_envs=8,
        n_epochs=1,
        net_arch=[16],
        n_workers=0,
        eval_every=128,
        eval_episodes=1,
    )
    return TrainConfig(**{**fields, **overrides})


def tiny_run_specs(root: Path, scenario: str) -> list:
    """Two tiny training runs (seeds 0 and 1) of one ablation group, under ``root``."""
    from agents.experiment import RunSpec

    return [
        RunSpec(f"tiny/ttc/seed_{k}", tiny_train_config(scenario, seed=k), root / "tiny" / "ttc" / f"seed_{k}", 2)
        for k in (0, 1)
    ]


def blocked_obstacle_case() -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """av_0 at 20 m/s (the lowest target speed) in the right main lane toward a stopped car at
    main + 80 m; av_1 alongside in the left lane blocks the only way around. Returns the
    scenario mapping and the ``reset`` placements."""
    sc = tiny_scenario_dict(
        autonomous={"main": 2, "ramp": 0},
        environmental={"main": 0, "ramp": 0},
        obstacles=[{"lane": 0, "position": 80.0}],
    )
    placements = [
        {"kind": "av", "origin": "main", "lane": 0, "pos": 100.0, "speed": 20.0},
        {"kind": "av", "origin": "main", "lane": 1, "pos": 100.0, "speed": 20.0},
    ]
    return sc, placements


def xvfb_run() -> str:
    """The ``xvfb-run`` binary; skips the test without it (fails it under TTC_SUMO_REQUIRE_GUI)."""
    binary = shutil.which("xvfb-run")
    if binary is None:
        if os.environ.get("TTC_SUMO_REQUIRE_GUI"):
            pytest.fail("xvfb-run is required (TTC_SUMO_REQUIRE_GUI is set) but not installed")
        pytest.skip("xvfb-run not installed (apt-get install -y xvfb)")
    return binary
