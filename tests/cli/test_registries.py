"""The CLI reads its choices from the registries: a new observation, safety layer, method or
executor is one module and its registration (or a ``--plugin`` module), and the CLI offers it,
documents it, checks it and runs it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from agents.executors import EXECUTORS, ExecutorEntry
from agents.methods import METHODS, Method
from tests.helpers import tiny_scenario_dict
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.observations import OBSERVATIONS
from ttc_sumo.registry import PLUGIN_ENV, import_plugin
from ttc_sumo.safety import SAFETY_LAYERS
from ttc_sumo_cli.experiment import _executor, experiment_methods
from ttc_sumo_cli.main import build_parser, main, plugins
from ttc_sumo_cli.options import policy_env_options

#: A plugin module: a toy observation and a toy safety layer (the protocols of
#: ttc_sumo/observations/base.py and ttc_sumo/safety/base.py), registered when it is imported.
PLUGIN = '''
"""Toys: each AV's own speed as its observation, and a layer that keeps every action."""

import numpy as np
from gymnasium import spaces

from ttc_sumo.observations import OBSERVATIONS
from ttc_sumo.safety import SAFETY_LAYERS, SafetyLayerType, SafetyResult


class Speeds:
    description = "each AV's own speed / 40 m/s"
    needs_positions = False
    kernel_modules = ()

    def space(self, settings):
        return spaces.Box(0.0, 1.0, (1,), dtype=np.float32)

    def observe(self, inp):
        return np.clip(inp.readings.speed[inp.ego, None] / 40.0, 0.0, 1.0).astype(np.float32)


class KeepEverything:
    def check(self, snap, road, proposed):
        return SafetyResult(executed=dict(proposed))


OBSERVATIONS.register("toy", Speeds(), replace=True)
SAFETY_LAYERS.register(
    "toy",
    SafetyLayerType(
        "keeps every action (a test's)", build=lambda ctx: KeepEverything(), label=lambda s: "toy", uses_threshold=True
    ),
    replace=True,
)
'''
PLUGIN_MODULE = "ttc_sumo_test_toys"


def _write_plugin(root: Path) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / f"{PLUGIN_MODULE}.py").write_text(PLUGIN)
    return root


@pytest.fixture
def toy_plugin(tmp_path, monkeypatch) -> Iterator[None]:
    """The toy observation and layer, registered through the plugin module for one test only."""
    monkeypatch.syspath_prepend(str(_write_plugin(tmp_path)))
    monkeypatch.setenv(PLUGIN_ENV, "")  # import_plugin adds the module; restored after the test
    import_plugin(PLUGIN_MODULE)
    try:
        yield
    finally:
        OBSERVATIONS.unregister("toy")
        SAFETY_LAYERS.unregister("toy")
        sys.modules.pop(PLUGIN_MODULE, None)


@dataclass
class ToyExecutor:
    """Runs every spec in this process, in order."""

    tag: str = ""

    def map(self, fn, specs):
        return [fn(s) for s in specs]


@pytest.fixture
def toy_method_and_executor() -> Iterator[None]:
    METHODS.register("toy", Method("toy", EnvConfig(obs="ttc_goal", safety="scs-brake"), "PPO, toy", paper=True))
    EXECUTORS.register("toy", ExecutorEntry("toy", "a test's executor", ToyExecutor))
    try:
        yield
    finally:
        METHODS.unregister("toy")
        EXECUTORS.unregister("toy")


def _help(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit):
        build_parser().parse_args([*argv, "--help"])
    return " ".join(capsys.readouterr().out.split())


def _tiny_scenario(tmp_path: Path) -> str:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(tiny_scenario_dict()))
    return str(path)


@pytest.mark.sumo
def test_a_registered_observation_and_layer_run_from_the_cli(toy_plugin, tmp_path, capsys):
    for command in ("run", "eval", "train", "replay"):
        text = _help([command], capsys)
        assert "{kinematic,ttc,ttc_goal,ttc_goal_mask,toy}" in text and "toy: each AV's own speed / 40 m/s" in text, (
            command
        )
        assert "{none,scs,scs-brake,shield,shield-least,shield-yield,shield-seek,sumo,toy}" in text
        assert "toy: keeps every action (a test's)" in text
    out = tmp_path / "toy.json"
    argv = ["run", "--obs", "toy", "--safety", "toy", "--episodes", "1", "--scenario", _tiny_scenario(tmp_path)]
    assert main([*argv, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert (data["obs"], data["safety"], len(data["episodes"])) == ("toy", "toy", 1)
    assert "obs=toy toy seed=0" in capsys.readouterr().out
    # the cross-flag checks read the registry: the toy layer reads --ttc-threshold, shield does not
    args = build_parser().parse_args(["run", "--safety", "toy", "--ttc-threshold", "2"])
    assert policy_env_options(args, "random").ttc_threshold == 2
    assert main(["run", "--safety", "shield", "--ttc-threshold", "2"]) == 2
    assert "drop it or use --safety scs|scs-brake|toy" in capsys.readouterr().err


def test_unregistered_toys_are_gone(capsys):
    assert "toy" not in OBSERVATIONS and "toy" not in SAFETY_LAYERS
    with pytest.raises(SystemExit):
        main(["run", "--obs", "toy"])
    assert "invalid choice: 'toy'" in capsys.readouterr().err


def _cli(argv: list[str], plugin_dir: Path) -> subprocess.CompletedProcess:
    code = "import sys; from ttc_sumo_cli.main import main; sys.exit(main(sys.argv[1:]))"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(plugin_dir), os.environ.get("PYTHONPATH")]))}
    return subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, env=env)


def test_the_plugin_option_imports_its_module_before_the_choices_are_made(tmp_path):
    plugin_dir = _write_plugin(tmp_path / "plugins")
    helped = _cli(["--plugin", PLUGIN_MODULE, "run", "--help"], plugin_dir)
    assert helped.returncode == 0 and "{kinematic,ttc,ttc_goal,ttc_goal_mask,toy}" in helped.stdout, helped.stderr
    assert "{none,scs,scs-brake,shield,shield-least,shield-yield,shield-seek,sumo,toy}" in helped.stdout
    without = _cli(["run", "--obs", "toy"], plugin_dir)
    assert without.returncode == 2 and "invalid choice: 'toy'" in without.stderr
    missing = _cli(["--plugin", "no_such_plugin_module", "run"], plugin_dir)
    assert missing.returncode == 2
    assert missing.stderr == (
        "ttc-sumo: error: plugin module 'no_such_plugin_module' cannot be imported: "
        "No module named 'no_such_plugin_module'\n"
    )


@pytest.mark.sumo
def test_a_plugin_module_runs_from_the_cli(tmp_path):
    plugin_dir = _write_plugin(tmp_path / "plugins")
    out = tmp_path / "toy.json"
    argv = [f"--plugin={PLUGIN_MODULE}", "run", "--obs", "toy", "--safety", "toy", "--episodes", "1"]
    proc = _cli([*argv, "--scenario", _tiny_scenario(tmp_path), "--json", str(out)], plugin_dir)
    assert proc.returncode == 0, proc.stderr
    assert (json.loads(out.read_text())["obs"], json.loads(out.read_text())["safety"]) == ("toy", "toy")


@pytest.mark.sumo
def test_worker_processes_know_the_plugins_names(tmp_path):
    """``heldout`` runs its episodes in worker processes, which import the ``--plugin`` modules too
    (through the environment they inherit)."""
    plugin_dir = _write_plugin(tmp_path / "plugins")
    out = tmp_path / "heldout"
    argv = ["--plugin", PLUGIN_MODULE, "heldout", "--policy", "idle", "--obs", "toy", "--safety", "toy"]
    proc = _cli([*argv, "--episodes", "1", "--workers", "1", "--out", str(out)], plugin_dir)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 1 and not summary.get("failed"), summary


def test_plugins_are_the_options_before_the_command():
    argv = ["-v", "--plugin", "a", "--plugin=b.c", "run", "--plugin", "not_global"]
    assert list(plugins(argv)) == ["a", "b.c"]
    assert list(plugins(["--version"])) == [] and list(plugins(["--plugin"])) == [""]


def test_a_registered_method_is_an_ablation_choice(toy_method_and_executor, capsys):
    ex = build_parser().parse_args(["experiment", "ablation", "--task", "simple", "--safety", "scs-brake"])
    assert experiment_methods(ex) == ("toy",)
    ex = build_parser().parse_args(["experiment", "ablation", "--task", "simple", "--safety", "shield"])
    assert experiment_methods(ex) == (
        "ttc_shield",
        "ttc_goal_shield",
        "ttc_goal_mask_shield",
        "ttc_goal_shield_penalty",
        "ttc_goal_mask_shield_penalty",
        "ttc_goal_shield_slow",
        "ttc_goal_shield_slow_missed",
        "ttc_goal_mask_shield_slow",
        "ttc_goal_mask_shield_slow_missed",
    )
    assert "the paper's kinematic ttc ttc_scs toy; also ttc_shield" in _help(["experiment"], capsys)


def test_a_registered_executor_is_an_executor_choice_and_built_by_its_entry(toy_method_and_executor, capsys):
    args = build_parser().parse_args(["experiment", "ablation", "--task", "simple", "--executor", "toy"])
    assert args.executor == "toy" and isinstance(_executor(args), ToyExecutor)  # not taken for Ray
    args = build_parser().parse_args(["experiment", "ablation", "--task", "simple", "--executor", "toy"])
    args.max_retries = 3
    with pytest.raises(ValueError, match="--max-retries configures the Ray executor: add --executor ray"):
        _executor(args)
    assert "toy: a test's executor" in _help(["experiment"], capsys)
