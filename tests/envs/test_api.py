"""The PettingZoo and Gymnasium APIs and the CLI, on the real SUMO."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import ttc_sumo  # noqa: F401  (registers ttc_sumo/RampMerge-v0)
from ttc_sumo_cli.main import main

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize(("obs", "safety"), [("kinematic", "none"), ("ttc", "scs")])
def test_parallel_api(make_env, obs, safety):
    env = make_env("simple", obs=obs, safety=safety)
    parallel_api_test(env, num_cycles=200)


_PLAIN_CHECK_ENV = """
import warnings, gymnasium
from gymnasium.utils.env_checker import check_env
import ttc_sumo
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    env = gymnasium.make("ttc_sumo/RampMerge-v0", scenario="single", obs="ttc", safety="scs")
    check_env(env.unwrapped)  # no flags: it also builds an env per render mode (human: sumo-gui)
    env.close()
print("warnings:", [str(w.message) for w in caught])
"""


@pytest.mark.gui
def test_plain_check_env_passes_with_a_display():
    from tests.helpers import xvfb_run

    cmd = [xvfb_run(), "-a", "--server-args", "-screen 0 1280x720x24 -nolisten tcp"]
    out = subprocess.run([*cmd, sys.executable, "-c", _PLAIN_CHECK_ENV], capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "warnings: []"


def test_gymnasium_make_and_check_env():
    env = gymnasium.make("ttc_sumo/RampMerge-v0", scenario="single")
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=1)
        assert env.observation_space.contains(obs)
        obs, reward, term, trunc, info = env.step(1)
        assert set(info["reward_terms"]) == {"collision", "arrival", "speed", "lane_change", "missed"}
    finally:
        env.close()


def test_gymnasium_view_refuses_multi_av_scenarios():
    with pytest.raises(ValueError, match="exactly one"):
        gymnasium.make("ttc_sumo/RampMerge-v0", scenario="simple")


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


def test_scs_brake_without_the_scs_is_refused(capsys):
    from agents.train import TrainConfig
    from ttc_sumo.envs.ramp_merge import RampMergeEnv

    with pytest.raises(ValueError, match="scs\n  Extra inputs are not permitted"):
        RampMergeEnv("simple", obs="ttc", scs=True)  # one spelling: safety="scs"
    with pytest.raises(ValueError, match="scs_brake extends the safety check"):
        TrainConfig(scs=False, scs_brake=True)  # the flat keys of old config.json files
    assert main(["run", "--scenario", "simple", "--no-scs", "--scs-brake", "--episodes", "1"]) == 2
    assert "--scs-brake extends the SCS: drop --no-scs" in capsys.readouterr().err


def test_cli_netgen(tmp_path):
    assert main(["netgen", "--scenario", "hard", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "ramp_merge.net.xml").exists() and (tmp_path / "ramp_merge.sumocfg").exists()
    assert (tmp_path / "ramp_merge.nod.xml").exists() and (tmp_path / "ramp_merge.edg.xml").exists()


def test_layers_point_down():
    # the env package alone: neither the training package nor the CLI comes with it
    code = (
        "import sys, ttc_sumo, ttc_sumo.envs.ramp_merge, ttc_sumo.envs.gym_env, ttc_sumo.safety.shield;"
        "import ttc_sumo.envs.trace;"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('agents', 'ttc_sumo_cli'));"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_ray_is_imported_only_by_the_ray_executor():
    code = (
        "import sys, ttc_sumo.envs.ramp_merge, agents, agents.experiment, agents.train, ttc_sumo_cli.main;"
        "assert 'ray' not in sys.modules, 'ray imported';"
        "import agents.ray_executor; assert 'ray' not in sys.modules, 'ray imported by the module'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_version_and_python_dash_m(capsys):
    proc = subprocess.run([sys.executable, "-m", "ttc_sumo", "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.startswith("ttc-sumo 0.") and "eclipse-sumo 1." in proc.stdout


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["run", "--seed", "-5"], "argument --seed: -5 is out of range"),
        (["run", "--ttc-threshold", "2"], "--ttc-threshold is the SCS's threshold and does nothing with --safety none"),
        (["train", "--workers", "-1", "--out", "OUT"], "--workers: Input should be greater than or equal to 0"),
        (["train", "--n-steps", "16", "--n-envs", "2", "--out", "OUT"], "--batch-size 64 is larger than one update"),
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
    assert not any(name in err for name in ("n_workers", "batch_size", "ttc_threshold", "pydantic"))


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
