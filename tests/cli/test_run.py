"""``ttc-sumo run`` and ``eval``: metrics and JSON, one-line errors in flags, outputs checked
first, the one spelling of the safety layer (``--safety``), ``--version``."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time

import numpy as np
import pytest

from ttc_sumo_cli.main import build_parser, main
from ttc_sumo_cli.options import policy_env_options

pytestmark = pytest.mark.sumo


def test_cli_run_writes_json(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert (
        main(
            ["run", "--scenario", "simple", "--policy", "random", "--episodes", "2", "--seed", "3", "--json", str(out)]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "mean" in printed and "arrivals" in printed
    data = json.loads(out.read_text())
    assert data["scenario"] == "simple" and data["policy"] == "random" and data["seed"] == 3
    assert len(data["episodes"]) == 2
    for key in ("arrivals", "collisions", "missed", "mean_speed", "steps", "sim_time"):
        assert key in data["episodes"][0] and key in data["mean"]
    ep = data["episodes"][0]
    assert 0 <= ep["arrivals"] + ep["collisions"] + ep["missed"] + ep["timeouts"] == 4
    stamp = data["provenance"]  # where the numbers came from
    assert stamp["command"] == f"ttc-sumo run --scenario simple --policy random --episodes 2 --seed 3 --json {out}"
    assert len(stamp["commit"]) == 40 and stamp["libraries"]["libsumo"] and stamp["wall_s"] > 0


def test_cli_errors_are_one_line(tmp_path, capsys, write_scenario):
    bad = write_scenario({"name": "x", "autonomous": {"main": 1}, "speed": 3})
    assert main(["run", "--scenario", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ttc-sumo: error:") and "speed: unknown field" in err and "Traceback" not in err
    broken = tmp_path / "broken.net.xml"
    broken.write_text("<net><edge id='x'")
    bad_net = write_scenario({"name": "x", "autonomous": {"main": 1}, "net_file": str(broken)}, "b.yaml")
    assert main(["run", "--scenario", str(bad_net), "--episodes", "1"]) == 2
    assert "cannot read net file" in capsys.readouterr().err


def test_cli_output_paths_are_checked_before_any_episode(tmp_path, capsys):
    # run/eval write a trace per episode into a directory: a .jsonl name is refused, not made a directory
    assert main(["run", "--episodes", "1", "--save-trace", str(tmp_path / "x.jsonl")]) == 2
    assert "--save-trace" in capsys.readouterr().err and not (tmp_path / "x.jsonl").exists()
    # a --record directory with frames of an earlier recording would mix the two
    rec = tmp_path / "rec"
    rec.mkdir()
    (rec / "frame_0000.png").write_bytes(b"")
    assert main(["replay", "--policy", "idle", "--record", str(rec)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--record" in err and "earlier recording" in err


def test_version_and_python_dash_m(capsys):
    proc = subprocess.run([sys.executable, "-m", "ttc_sumo", "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.startswith("ttc-sumo 0.") and "eclipse-sumo 1." in proc.stdout


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["run", "--seed", "-5"], "argument --seed: -5 is out of range"),
        (["run", "--ttc-threshold", "2"], "--ttc-threshold does nothing with --safety none"),
        (["run", "--safety", "shield", "--ttc-threshold", "2"], "--ttc-threshold does nothing with --safety shield"),
        (["run", "--safety", "scs", "--ttc-threshold", "0"], "--ttc-threshold: Input should be greater than 0"),
        (["train", "--workers", "-1", "--out", "OUT"], "--workers: Input should be greater than or equal to 0"),
        (["train", "--n-steps", "16", "--n-envs", "2", "--out", "OUT"], "--batch-size 64 is larger than one update"),
        (["train", "--worker-backend", "ray", "--out", "OUT"], "--worker-backend 'ray' places the SUMO workers"),
        (["replay", "--trace", "x.jsonl", "--scenario", "hard"], "--trace replays the recorded episode as it was"),
        (["replay", "--trace", "x.jsonl"], "--trace x.jsonl: no such file"),
    ],
)
def test_cli_errors_speak_in_flags(argv, expected, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with contextlib.suppress(SystemExit):  # argparse's own errors exit 2 themselves
        assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") <= 2 and "Traceback" not in err
    assert not any(name in err for name in ("n_workers", "worker_backend", "batch_size", "ttc_threshold", "pydantic"))


def test_a_killed_run_keeps_its_finished_episodes(tmp_path):
    out = tmp_path / "m.json"
    cmd = [sys.executable, "-m", "ttc_sumo_cli", "run", "--scenario", "simple", "--episodes", "100000"]
    cmd += ["--json", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not out.exists():
            time.sleep(0.1)
        time.sleep(0.5)
    finally:
        proc.kill()  # no chance to clean up
        proc.wait()
    data = json.loads(out.read_text())  # never half a file
    assert data["partial"] is True and 1 <= len(data["episodes"]) < 100000
    assert data["mean"]["arrivals"] == pytest.approx(np.mean([e["arrivals"] for e in data["episodes"]]), abs=1e-4)


@pytest.mark.parametrize(
    ("argv", "safety", "threshold"),
    [
        ([], "none", 3.0),
        (["--safety", "scs"], "scs", 3.0),
        (["--safety", "scs-brake", "--ttc-threshold", "4"], "scs-brake", 4.0),
        (["--safety", "shield"], "shield", 3.0),
        (["--safety", "sumo"], "sumo", 3.0),
    ],
)
def test_safety_is_the_one_spelling_of_the_layer(argv, safety, threshold):
    args = build_parser().parse_args(["run", *argv])
    config = policy_env_options(args, "random")
    assert (config.safety, config.ttc_threshold, config.obs, config.reset) == (safety, threshold, "kinematic", "reload")
    assert config.scs == (safety in ("scs", "scs-brake")) and config.scs_brake == (safety == "scs-brake")


@pytest.mark.parametrize("old", ["--scs", "--no-scs", "--scs-brake", "--no-scs-brake"])
def test_the_old_spellings_of_the_layer_are_gone(old, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", old, "--episodes", "1"])
    assert exc.value.code == 2 and f"unrecognized arguments: {old}" in capsys.readouterr().err


def test_cli_safety_errors_are_one_line(capsys):
    assert main(["run", "--policy", "sumo", "--safety", "shield", "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--safety shield" in err and "sumo" in err
    assert main(["replay", "--policy", "sumo", "--safety", "scs"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--safety scs wraps a policy's actions" in err
    with pytest.raises(SystemExit) as exc:
        main(["run", "--safety", "bogus"])
    assert exc.value.code == 2 and "invalid choice: 'bogus'" in capsys.readouterr().err
    assert main(["run", "--episodes", "0"]) == 2
    assert capsys.readouterr().err == "ttc-sumo: error: --episodes must be >= 1\n"
