"""scripts/study/: new_run_check.py's leave-one-out bracket, remade from result files
(``--rebracket``), thresholds_plot.py's figure, and the errors they give. No SUMO."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def nrc() -> ModuleType:
    spec = importlib.util.spec_from_file_location("new_run_check", ROOT / "scripts" / "study" / "new_run_check.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _study(tmp_path: Path, means: list[float]) -> Path:
    """Runs whose suite episodes are mean -+ 1 (arrivals and m/s alike), plus one failed episode."""
    study = tmp_path / "study"
    for k, m in enumerate(means):
        run = study / "simple" / "m" / f"seed_{k}"
        run.mkdir(parents=True)
        with (run / "episodes.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, ["seed", "status", "arrivals", "mean_speed"])
            w.writeheader()
            for i in range(100):
                v = m + (1.0 if i % 2 else -1.0)
                w.writerow({"seed": i, "status": "ok", "arrivals": v, "mean_speed": v})
            w.writerow({"seed": 100, "status": "error", "arrivals": 99.0, "mean_speed": 99.0})
    return study


def _result(fresh: list[float]) -> dict:
    runs = [
        {
            "run": f"seed_{k}",
            **{m: {"fresh": v, "lo": 0.0, "hi": 0.0, "inside": False} for m in ("arrivals", "mean_speed")},
        }
        for k, v in enumerate(fresh)
    ]
    return {
        "task": "simple",
        "method": "m",
        "fresh_episodes": 100,
        "runs": runs,
        "inside": {},
        "provenance": {"commit": "x"},
    }


def test_rebracket_remakes_each_bracket_from_the_other_runs(nrc, tmp_path):
    study = _study(tmp_path, [10.0, 11.0, 12.0, 13.0])
    # seed_0's bracket from runs at 11, 12, 13: 12 +- t(2) * sqrt(1 * 4/3 + (100/99) / 100) = 12 +- 4.99,
    # clipped to the range of their episodes, [10, 14]: seed_0's fresh 10.5 is inside
    out = nrc.rebracket(_result([10.5, 11.0, 12.0, 20.0]), study)
    first = out["runs"][0]["arrivals"]
    assert (first["lo"], first["hi"]) == (10.0, 14.0)
    assert out["inside"] == {"arrivals": 3, "mean_speed": 3}  # seed_3's fresh 20 is outside
    assert [r["arrivals"]["inside"] for r in out["runs"]] == [True, True, True, False]


def test_rebracket_keeps_the_evaluation_provenance_and_names_what_is_missing(nrc, tmp_path):
    study = _study(tmp_path, [10.0, 11.0, 12.0])
    path = tmp_path / "check.json"
    path.write_text(json.dumps(_result([10.0, 11.0, 12.0])))
    assert nrc.main(["--rebracket", "--out", str(path), "--study", str(study)]) == 0
    saved = json.loads(path.read_text())
    assert saved["provenance"]["evaluated"] == {"commit": "x"} and "commit" in saved["provenance"]["bracketed"]
    path.write_text(json.dumps(_result([10.0, 11.0, 12.0, 13.0])))  # a run without a suite evaluation
    with pytest.raises(SystemExit) as exc:
        nrc.main(["--rebracket", "--out", str(path), "--study", str(study)])
    assert exc.value.code == 2


@pytest.mark.parametrize(
    "args, says",
    [
        (["--rebracket"], "--rebracket needs an existing result file"),
        (["--task", "simple"], "--method is required"),
        (["--task", "simple", "--method", "m", "--runs", "nowhere"], "--runs nowhere: no simple/m/"),
    ],
)
def test_bad_input_is_one_line_naming_the_flag(nrc, tmp_path, capsys, args, says):
    with pytest.raises(SystemExit) as exc:
        nrc.main([*args, "--out", str(tmp_path / "none.json")])
    assert exc.value.code == 2 and says in capsys.readouterr().err


@pytest.fixture
def thresholds_plot(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    monkeypatch.syspath_prepend(str(ROOT / "scripts" / "study"))  # as `python scripts/study/...` runs it
    spec = importlib.util.spec_from_file_location("thresholds_plot", ROOT / "scripts" / "study" / "thresholds_plot.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_sweep_figure_is_drawn_from_the_committed_files_and_never_overwrites_by_default(
    thresholds_plot, tmp_path, capsys
):
    out = tmp_path / "sweep.png"
    assert thresholds_plot.main(["--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for args, says in (
        (["--out", str(out)], "exists: pass --force"),
        (["--out", str(tmp_path)], "is a directory"),
        (["--out", str(tmp_path / "x.png"), "--study", str(tmp_path / "none")], "no threshold runs"),
    ):
        with pytest.raises(SystemExit) as exc:
            thresholds_plot.main(args)
        assert exc.value.code == 2 and says in capsys.readouterr().err


def _write_fcd(path: Path, rows: list[dict[str, tuple[str, float, float]]]) -> None:
    """A SUMO fcd file: one timestep (0.1 s apart) per row of vehicle -> (lane, pos, speed)."""
    steps = "".join(
        f'<timestep time="{t / 10}">'
        + "".join(f'<vehicle id="{v}" lane="{ln}" pos="{p}" speed="{s}"/>' for v, (ln, p, s) in row.items())
        + "</timestep>"
        for t, row in enumerate(rows)
    )
    path.write_text(f"<fcd-export>{steps}</fcd-export>")


def test_lane_change_order_finds_same_step_entries_into_one_lane(tmp_path):
    # step 1: the AV (accel_0 -> accel_1) and car c1 (accel_2 -> accel_1, 20 m behind the AV's
    # front: a 15 m gap behind its rear) enter lane 1 together; c2 changes too, but into lane 2
    # (not the AV's lane), and c3 enters accel_1 from accel_0, the AV's own side
    spec = importlib.util.spec_from_file_location("lco", ROOT / "scripts" / "guarantee" / "lane_change_order.py")
    lco = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(lco)
    rows = [
        {"av_0": ("accel_0", 80, 25), "c1": ("accel_2", 60, 25), "c2": ("accel_1", 120, 25), "c3": ("accel_0", 10, 20)},
        {"av_0": ("accel_1", 82.5, 25), "c1": ("accel_1", 62.5, 25), "c2": ("accel_2", 122.5, 25),
         "c3": ("accel_1", 12, 20)},
    ]  # fmt: skip
    _write_fcd(tmp_path / "fcd.xml", rows)
    assert lco.premise_used(lco.read_fcd(tmp_path / "fcd.xml"), 5.0, 4.5, 2.5) == 0  # c1 changed, c2 is ahead
    found = lco.same_step_entries(lco.read_fcd(tmp_path / "fcd.xml"), 5.0)
    assert found == [
        {"step": 1, "av": "av_0", "car": "c1", "lane": "accel_1", "car_behind": True, "gap": 15.0,
         "av_speed": 25.0, "car_speed": 25.0}
    ]  # fmt: skip

    # the AV changes while c1 stays in lane 2, 15 m behind its rear: inside c1's secure gap (25 m
    # for 1 s at 25 m/s, + 2.5), so the change needed the premise; c3, 57.5 m behind, does not count
    stay = [
        {"av_0": ("accel_0", 80, 25), "c1": ("accel_2", 60, 25), "c3": ("accel_2", 20, 25)},
        {"av_0": ("accel_1", 82.5, 25), "c1": ("accel_2", 62.5, 25), "c3": ("accel_2", 22.5, 25)},
    ]
    _write_fcd(tmp_path / "stay.xml", stay)
    assert lco.premise_used(lco.read_fcd(tmp_path / "stay.xml"), 5.0, 4.5, 2.5) == 1
    assert lco.same_step_entries(lco.read_fcd(tmp_path / "stay.xml"), 5.0) == []
