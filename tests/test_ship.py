"""scripts/controllers/ship.py: which seed ships, what it refuses, and the README it keeps. No SUMO."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def ship(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    spec = importlib.util.spec_from_file_location("ship", ROOT / "scripts" / "controllers" / "ship.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "CONTROLLERS", tmp_path / "controllers")  # never the committed ones
    (tmp_path / "controllers").mkdir()
    return module


def _run(method_dir: Path, seed: int, arrivals: float, collisions: float) -> Path:
    run = method_dir / f"seed_{seed}"
    run.mkdir(parents=True)
    (run / "model.zip").write_bytes(b"")
    (run / "done.json").write_text(json.dumps({"final": {"arrivals": arrivals, "collisions": collisions}}))
    return run


def test_the_lower_median_by_arrivals_then_fewer_crashes_ships(ship, tmp_path):
    runs = tmp_path / "runs" / "simple" / "ttc"
    _run(runs, 0, 3.9, 0.0)
    _run(runs, 1, 3.5, 0.0)
    _run(runs, 2, 3.7, 0.1)
    _run(runs, 3, 3.7, 0.0)  # same arrivals as seed 2, fewer crashes: ranked above it
    (runs / "seed_4").mkdir()  # no model: not a finished run
    # ranked 3.5 (1), 3.7 with 0.1 (2), 3.7 with 0.0 (3), 3.9 (0): the lower median of four is seed 2
    assert ship.median_seed(runs).name == "seed_2"
    study = tmp_path / "study"
    for seed, arrivals in ((0, 3.6), (1, 3.8), (3, 3.7)):  # held-out: seed 2 was not evaluated there
        (study / f"seed_{seed}").mkdir(parents=True)
        summary = {"arrivals": {"mean": arrivals}, "collisions": {"mean": 0.0}}
        (study / f"seed_{seed}" / "summary.json").write_text(json.dumps(summary))
    assert ship.median_seed(runs, study).name == "seed_3"
    assert ship.median_seed(tmp_path / "runs" / "hard" / "ttc") is None


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--runs", "nope"], "--runs nope is not a directory"),
        (["--methods", "ttc_sccs"], "invalid choice: 'ttc_sccs'"),
        (["--tasks", "medium"], "invalid choice: 'medium'"),
        (["--runs", "{tmp}/empty"], "no finished run"),
        (["--runs", "{tmp}/runs", "--heldout", "{tmp}/runs/simple/ttc/seed_0/done.json"], "--heldout"),
        (["--runs", "{tmp}/runs", "--methods", "ttc"], "would replace simple_ttc.zip"),
    ],
)
def test_bad_input_stops_before_anything_is_written(ship, tmp_path, capsys, argv, says):
    _run(tmp_path / "runs" / "simple" / "ttc", 0, 3.9, 0.0)
    (tmp_path / "empty").mkdir()
    committed = ship.CONTROLLERS / "simple_ttc.zip"
    committed.write_bytes(b"committed")
    with pytest.raises(SystemExit) as stop:
        ship.main([a.format(tmp=tmp_path) for a in argv])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert says in err
    assert committed.read_bytes() == b"committed"
    assert sorted(p.name for p in ship.CONTROLLERS.iterdir()) == ["simple_ttc.zip"]


def test_the_readme_keeps_its_prose_and_the_rows_not_shipped_again(ship):
    readme = ship.CONTROLLERS / "README.md"
    old_hard = "| hard | ttc | seed_8 | `hard_ttc.zip` | 7.00 / 7.00 | 0.80 / 0.80 | 0.10 / 0.10 | 26.0 / 26.0 |"
    old_simple = "| simple | ttc | seed_1 | `simple_ttc.zip` | 1.00 / 1.00 | 0.00 / 0.00 | 0.00 / 0.00 | 1.0 / 1.0 |"
    rule = "|---|---|---|---|---|---|---|---|"
    readme.write_text("\n".join(["# Ours", "a note", ship.TABLE_HEAD, rule, old_hard, old_simple]) + "\n")
    metrics = {"arrivals": 3.76, "collisions": 0.01, "missed": 0.09, "mean_speed": 27.34}
    ship.write_readme("simple", "ttc", "seed_9", "simple_ttc.zip", metrics, metrics)
    new_simple = "| simple | ttc | seed_9 | `simple_ttc.zip` | 3.76 / 3.76 | 0.01 / 0.01 | 0.09 / 0.09 | 27.3 / 27.3 |"
    assert readme.read_text().splitlines() == ["# Ours", "a note", ship.TABLE_HEAD, rule, new_simple, old_hard]
