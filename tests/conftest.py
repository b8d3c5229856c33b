"""Shared fixtures (real SUMO, no mocks); the helpers they use are in :mod:`tests.helpers`."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

# Nets built for non-shipped geometries go to a private cache, not the user's, removed at exit
# (subprocesses of the tests inherit it through the environment).
if "XDG_CACHE_HOME" not in os.environ:
    os.environ["XDG_CACHE_HOME"] = tempfile.mkdtemp(prefix="ttc_sumo_test_cache_")
    atexit.register(shutil.rmtree, os.environ["XDG_CACHE_HOME"], ignore_errors=True)
# SB3 makes an (empty) logger folder in the system temp dir for each learn() without one of its own
if "SB3_LOGDIR" not in os.environ:
    os.environ["SB3_LOGDIR"] = tempfile.mkdtemp(prefix="ttc_sumo_test_sb3_")
    atexit.register(shutil.rmtree, os.environ["SB3_LOGDIR"], ignore_errors=True)


@pytest.fixture
def write_scenario(tmp_path: Path):
    """Write a scenario mapping (or raw text) to a YAML file and return its path."""

    def _write(data: dict[str, Any] | str, name: str = "scenario.yaml") -> Path:
        path = tmp_path / name
        path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
        return path

    return _write


@pytest.fixture
def make_env() -> Iterator:
    """Build RampMergeEnv instances and always close them (libsumo: one per process)."""
    from ttc_sumo.envs.ramp_merge import RampMergeEnv
    from ttc_sumo.road.scenario import scenario_from_dict

    made = []

    def _make(scenario: dict[str, Any] | str = "simple", **kwargs: Any) -> RampMergeEnv:
        sc = scenario_from_dict(scenario) if isinstance(scenario, dict) else scenario
        env = RampMergeEnv(sc, **kwargs)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()
