"""What people see: rgb_array frames, sumo-gui screenshots (Xvfb), traces, the ssm report."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.reference import RandomPolicy
from agents.replay import TraceMismatch, replay_episode
from tests.helpers import xvfb_run
from ttc_sumo.envs.trace import read_trace
from ttc_sumo.viz.render import ASPHALT_GREY, AV_GREEN, LEGEND, LEGEND_PX
from ttc_sumo_cli.main import main

pytestmark = pytest.mark.sumo


def test_rgb_array_frames_have_the_right_shape_and_move(make_env):
    env = make_env("simple", render_mode="rgb_array", render_size=(640, 200))
    env.reset(seed=4)
    frames = []
    for _ in range(4):
        env.step({a: 1 for a in env.agents})
        frames.append(env.render())
    assert all(f.shape == (200, 640, 3) and f.dtype == np.uint8 for f in frames)
    assert any(not np.array_equal(a, b) for a, b in zip(frames, frames[1:], strict=False))
    green = np.all(frames[0] == np.array(AV_GREEN, dtype=np.uint8), axis=-1)
    assert green[LEGEND_PX:].sum() > 20  # AVs are drawn
    band = frames[0][:LEGEND_PX]
    for _, color in LEGEND:  # the legend shows every colour
        assert np.all(band == np.array(color, dtype=np.uint8), axis=-1).sum() >= 50
    clock = [f[:LEGEND_PX, -120:] for f in frames]  # the sim time, top right
    assert not np.array_equal(clock[0], clock[1])
    road = frames[0][LEGEND_PX:]
    asphalt = np.all(road == np.array(ASPHALT_GREY, dtype=np.uint8), axis=-1)
    rows = np.flatnonzero(asphalt.any(axis=1))
    assert rows.min() > 10 and road.shape[0] - rows.max() > 10  # the road is framed, not cut


def test_trace_round_trip_is_exact_and_a_changed_trace_is_caught(tmp_path):
    trace_path = tmp_path / "ep.jsonl"
    first = replay_episode("simple", RandomPolicy(), seed=12, obs="ttc", safety="scs", save_trace=trace_path)
    trace = read_trace(trace_path)
    assert trace.header["seed"] == 12 and trace.header["env"]["safety"] == "scs" and trace.config.scs
    assert len(trace.decisions) == first.decisions and trace.episode == first.metrics
    from agents.reference import TracePolicy
    from ttc_sumo.road.scenario import Scenario

    again = replay_episode(
        Scenario.model_validate(trace.header["scenario"]),
        TracePolicy(trace),
        12,
        obs="ttc",
        safety="scs",
        expected=trace,
    )
    assert again.metrics == first.metrics and again.decisions == first.decisions
    trace.decisions[3]["vehicles"]["speed"][0] += 0.5
    with pytest.raises(TraceMismatch, match="decision 3: vehicle speed"):
        replay_episode(
            Scenario.model_validate(trace.header["scenario"]),
            TracePolicy(trace),
            12,
            obs="ttc",
            safety="scs",
            expected=trace,
        )
    # the CLI reports the exact reproduction
    assert main(["replay", "--trace", str(trace_path)]) == 0


def test_report_builds_from_real_ssm_output(tmp_path, capsys):
    out = tmp_path / "sumo_out" / "random"
    assert (
        main(
            [
                "run",
                "--scenario",
                "simple",
                "--policy",
                "random",
                "--episodes",
                "2",
                "--seed",
                "5",
                "--sumo-output",
                str(out),
                "--json",
                str(tmp_path / "run.json"),
            ]
        )
        == 0
    )
    for k in (0, 1):
        for name in ("ssm.xml", "tripinfo.xml", "fcd.xml", "collisions.xml"):
            assert (out / f"episode_{k}" / name).stat().st_size > 0
    from ttc_sumo.viz.report import read_collisions, read_ssm

    # every AV crash but a barrier hit is a SUMO collision the AV took part in
    episodes = json.loads((tmp_path / "run.json").read_text())["episodes"]
    assert sum(e["collisions"] for e in episodes) > 0
    for k, e in enumerate(episodes):
        crashes = read_collisions(out / f"episode_{k}" / "collisions.xml")
        avs = {v for c in crashes for v in (c["collider"], c["victim"]) if v.startswith("av_")}
        assert len(avs) == e["collisions"] - e["barrier"]

    conflicts = [c for k in (0, 1) for c in read_ssm(out / f"episode_{k}" / "ssm.xml")]
    assert conflicts and any(np.isfinite(c["min_ttc"]) for c in conflicts)
    capsys.readouterr()
    assert main(["report", str(out), "--out", str(tmp_path / "report")]) == 0
    written = [Path(p) for p in capsys.readouterr().out.split()]
    assert any(p.suffix == ".png" for p in written) and all(p.stat().st_size > 0 for p in written)


@pytest.mark.gui
@pytest.mark.slow
def test_gui_replay_writes_screenshots_showing_the_road(tmp_path):
    # xvfb-run -a picks a free display and waits for the server before it starts the command
    xvfb = [xvfb_run(), "-a", "--server-args", "-screen 0 1280x720x24 -nolisten tcp"]
    rec = tmp_path / "rec"
    cmd = [
        *xvfb,
        sys.executable,
        "-m",
        "ttc_sumo_cli",
        "replay",
        "--scenario",
        "simple",
        "--policy",
        "random",
        "--safety",
        "scs",
        "--seed",
        "3",
        "--gui",
        "--delay",
        "0",
        "--record",
        str(rec),
    ]
    # its own process group: on a hang, xvfb-run, Xvfb and the replay are all stopped (killing
    # xvfb-run alone once left the replay and its Xvfb running after the test); first, SIGABRT
    # makes the replay's faulthandler print where it waits
    env = {**os.environ, "PYTHONFAULTHANDLER": "1"}
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True, env=env
    )
    try:
        _, stderr = proc.communicate(timeout=240)
    except subprocess.TimeoutExpired:
        waiting = subprocess.run(
            ["ps", "-o", "pid=,stat=,wchan:20=,args=", "--sid", str(proc.pid)], capture_output=True, text=True
        ).stdout
        subprocess.run(["pkill", "-ABRT", "-g", str(proc.pid), "-f", "ttc_sumo_cli"], check=False)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=10)
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
        _, stderr = proc.communicate()
        pytest.fail(f"the sumo-gui replay hung for 240 s; its processes:\n{waiting}\nits stderr:\n{stderr}")
    assert proc.returncode == 0, f"exit {proc.returncode}; stderr:\n{stderr}"
    frames = sorted(rec.glob("frame_*.png"))
    assert len(frames) > 5 and (rec / "replay.gif").stat().st_size > 0
    from PIL import Image

    def vehicle_pixels(img: np.ndarray) -> int:  # vehicles in the paper's colours
        blue = (img[..., 2] > 150) & (img[..., 0] < 100)
        green = (img[..., 1] > 150) & (img[..., 0] < 100) & (img[..., 2] < 100)
        return int(blue.sum() + green.sum())

    images = [np.asarray(Image.open(f).convert("RGB")) for f in frames]
    img = images[len(images) // 2]
    assert img.shape[0] >= 200 and img.shape[1] >= 1000  # the 1280x480 window minus its toolbars
    dark = np.all(img < 40, axis=-1).mean()  # sumo-gui draws asphalt black on white
    light = np.all(img > 215, axis=-1).mean()
    assert dark > 0.05 and light > 0.3, (dark, light)
    # sumo-gui applies the view's tracking in its own thread: on a loaded machine the first few
    # screenshots may still show the spot before it (seen: frames 0-3 of 33); most must not
    shown = [vehicle_pixels(i) > 30 for i in images]
    assert sum(shown) >= 0.75 * len(shown) and all(shown[len(shown) // 4 :]), shown


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True
