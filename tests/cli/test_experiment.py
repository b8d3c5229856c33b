"""``ttc-sumo experiment``: the sweep end to end with a fake trainer, the executors' options."""

from __future__ import annotations

import importlib.util
import json

import pytest

from agents import experiment as ex
from tests.agents.test_experiment import _fake_run
from ttc_sumo_cli.main import main


def test_cli_threshold_sweep_end_to_end_with_a_fake_trainer(tmp_path, monkeypatch, capsys):
    def fake(spec):
        _fake_run(spec, 1.0)
        (spec.out / "final_eval.json").write_text(json.dumps({"episodes": [{"collisions": 1}] * 3}))
        return {}

    monkeypatch.setattr(ex, "run_training", fake)
    argv = [
        "experiment",
        "thresholds",
        "--thresholds",
        "1",
        "3",
        "--parallel",
        "1",
        "--runs",
        str(tmp_path / "r"),
        "--results",
        str(tmp_path / "res"),
        "--eval-episodes-final",
        "7",
    ]
    assert main(argv) == 0
    assert (tmp_path / "res" / "thresholds_collisions.png").exists()
    assert len((tmp_path / "res" / "thresholds_final.csv").read_text().splitlines()) == 3
    specs = ex.threshold_specs([1.0], tmp_path, final_eval_episodes=7)
    assert specs[0].final_eval_episodes == 7 and specs[0].config.eval_episodes == 5


def test_ray_flags_need_the_ray_executor(tmp_path, capsys):
    code = main(["experiment", "ablation", "--task", "simple", "--ray-address", "auto", "--runs", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err == "ttc-sumo: error: --ray-address configures the Ray executor: add --executor ray"
    code = main(["experiment", "ablation", "--task", "simple", "--executor", "ray", "--report-only"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err == "ttc-sumo: error: --report-only trains nothing: drop --executor ray"
    if importlib.util.find_spec("ray") is None:
        pytest.skip("Ray is not installed: its options are checked once it is")
    code = main(["experiment", "ablation", "--task", "simple", "--executor", "ray", "--cpus-per-run", "0"])
    assert code == 2 and capsys.readouterr().err.strip() == "ttc-sumo: error: --cpus-per-run must be > 0, got 0"


def test_experiment_arguments_are_checked_before_any_run(tmp_path, capsys):
    runs = ["--runs", str(tmp_path / "runs"), "--results", str(tmp_path / "res")]
    assert main(["experiment", "ablation", *runs]) == 2
    assert capsys.readouterr().err == "ttc-sumo: error: experiment ablation needs --task simple|hard\n"
    assert main(["experiment", "thresholds", "--safety", "shield", *runs]) == 2
    assert "the threshold sweep is of the SCS threshold (--safety scs)" in capsys.readouterr().err
    assert main(["experiment", "thresholds", "--methods", "ttc", *runs]) == 2
    assert "--methods picks ablation methods" in capsys.readouterr().err
    assert main(["experiment", "ablation", "--task", "simple", "--methods", "ttc", "--safety", "scs", *runs]) == 2
    assert "give --methods or --safety, not both" in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    assert main(["experiment", "ablation", "--task", "simple", "--runs", str(tmp_path / "file")]) == 2
    assert "--runs" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "res").exists()


def test_an_experiment_writes_a_fresh_directory_unless_told(tmp_path, monkeypatch):
    def fake(spec):
        _fake_run(spec, 1.0)
        (spec.out / "final_eval.json").write_text(json.dumps({"episodes": [{"collisions": 1}] * 3}))
        return {}

    monkeypatch.setattr(ex, "run_training", fake)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results").mkdir()  # the committed tables of a checkout
    argv = ["experiment", "ablation", "--task", "simple", "--seeds", "1", "--methods", "ttc", "--parallel", "1"]
    assert main(argv) == 0
    [fresh] = (tmp_path / "experiments").iterdir()
    assert fresh.name.startswith("ablation_simple_") and (fresh / "ablation_simple_final.csv").exists()
    assert not any((tmp_path / "results").iterdir())  # rebuilding the committed tables is explicit


def test_first_seed_trains_only_the_seeds_asked_for(tmp_path, monkeypatch, capsys):
    ran: list[str] = []

    def fake(spec):
        ran.append(spec.name)
        _fake_run(spec, 1.0)
        return {}

    monkeypatch.setattr(ex, "run_training", fake)
    runs = ["--runs", str(tmp_path / "runs"), "--results", str(tmp_path / "res"), "--parallel", "1"]
    argv = ["experiment", "ablation", "--task", "simple", "--methods", "ttc", "--seeds", "2", "--first-seed", "3"]
    assert main([*argv, *runs]) == 0
    assert ran == ["simple/ttc/seed_3", "simple/ttc/seed_4"]
    assert [s.config.seed for s in ex.ablation_specs("simple", 2, tmp_path, methods=["ttc"], first_seed=3)] == [3, 4]
    assert [s.config.seed for s in ex.threshold_specs([1.0], tmp_path, seeds=2, first_seed=5)] == [5, 6]
    capsys.readouterr()
    assert main(["experiment", "ablation", "--task", "simple", "--first-seed", "-1", *runs]) == 2
    assert capsys.readouterr().err == "ttc-sumo: error: --first-seed -1: run seeds are >= 0\n"
    assert main(["experiment", "ablation", "--task", "simple", "--seeds", "0", *runs]) == 2
    assert capsys.readouterr().err == "ttc-sumo: error: --seeds 0: train at least one seed\n"
