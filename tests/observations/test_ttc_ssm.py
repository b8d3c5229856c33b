"""Cross-check of our uniform TTC against SUMO's own ssm device, conflict by conflict.

A 2 km single-lane straight road is built with ``netgenerate``; three (follower, leader)
pairs of different lengths drive on it with Krauss (sigma 0): a fast follower inserted
close behind a slow leader (TTC down to ~2.3 s), one catching up from farther away, and
one whose leader accelerates away (TTC turns ``NA``). Every vehicle carries an
ssm device logging TTC trajectories; fcd output gives ``pos`` (lane position of the
front bumper) and ``speed`` at every step. For each conflict and time step we compute
``gap = leader_pos - leader_length - follower_pos`` and :func:`gap_ttc` with zero
accelerations, and compare with the ssm value (``NA`` <-> ``inf``).

The fcd ``pos`` is the front bumper: the agreement below with two different vehicle
lengths would fail for any other reference point (e.g. the centre).
"""

from __future__ import annotations

import math
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from ttc_reference.ttc import gap_ttc
from ttc_sumo.road.network import sumo_binary

pytestmark = pytest.mark.sumo

# SUMO is a hard dependency: the wheel's binaries, never a skip (sumo_binary raises with the fix).
SUMO = sumo_binary("sumo")
NETGENERATE = sumo_binary("netgenerate")

LENGTHS = {"slow": 5.0, "fast": 4.0, "escaping": 4.5, "steady": 3.0}
ROUTES = """<routes>
  <vType id="slow" length="5" maxSpeed="12" accel="2.6" decel="4.5" sigma="0"/>
  <vType id="fast" length="4" maxSpeed="25" accel="2.6" decel="4.5" sigma="0"/>
  <vType id="escaping" length="4.5" maxSpeed="20" accel="2.6" decel="4.5" sigma="0"/>
  <vType id="steady" length="3" maxSpeed="15" accel="2.6" decel="4.5" sigma="0"/>
  <route id="r" edges="A0B0"/>
  <vehicle id="L1" type="slow" route="r" depart="0" departPos="300" departSpeed="10"/>
  <vehicle id="F1" type="fast" route="r" depart="0" departPos="260" departSpeed="25" insertionChecks="none"/>
  <vehicle id="L2" type="slow" route="r" depart="0" departPos="900" departSpeed="12"/>
  <vehicle id="F2" type="fast" route="r" depart="0" departPos="820" departSpeed="20"/>
  <vehicle id="L3" type="escaping" route="r" depart="0" departPos="1400" departSpeed="5"/>
  <vehicle id="F3" type="steady" route="r" depart="0" departPos="1355" departSpeed="15"/>
</routes>
"""
VTYPE = {"L1": "slow", "F1": "fast", "L2": "slow", "F2": "fast", "L3": "escaping", "F3": "steady"}


def _run(cmd: list[str]) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, f"{cmd[0]} failed: {proc.stderr}"


@pytest.fixture(scope="module")
def sumo_outputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("ssm")
    net = d / "line.net.xml"
    _run(
        [
            NETGENERATE,
            "--grid",
            "--grid.x-number",
            "2",
            "--grid.y-number",
            "1",
            "--grid.length",
            "2000",
            "--default.lanenumber",
            "1",
            "--default.speed",
            "40",
            "--no-turnarounds",
            "-o",
            str(net),
        ]
    )
    routes = d / "pairs.rou.xml"
    routes.write_text(ROUTES)
    ssm, fcd = d / "ssm.xml", d / "fcd.xml"
    _run(
        [
            SUMO,
            "-n",
            str(net),
            "-r",
            str(routes),
            "--step-length",
            "0.1",
            "--end",
            "30",
            "--precision",
            "6",
            "--no-step-log",
            "--no-warnings",
            "--device.ssm.probability",
            "1",
            "--device.ssm.measures",
            "TTC",
            "--device.ssm.thresholds",
            "10",
            "--device.ssm.range",
            "100",
            "--device.ssm.trajectories",
            "true",
            "--device.ssm.file",
            str(ssm),
            "--fcd-output",
            str(fcd),
            "--fcd-output.attributes",
            "lane,pos,speed",
        ]
    )
    return ssm, fcd


def _fcd_states(fcd: Path) -> dict[tuple[float, str], tuple[str, float, float]]:
    states = {}
    for ts in ET.parse(fcd).getroot().iter("timestep"):
        t = round(float(ts.get("time")), 3)
        for v in ts.iter("vehicle"):
            states[(t, v.get("id"))] = (v.get("lane"), float(v.get("pos")), float(v.get("speed")))
    return states


def _conflicts(ssm: Path) -> list[tuple[str, str, list[float], list[float]]]:
    out = []
    for c in ET.parse(ssm).getroot().iter("conflict"):
        times = [round(float(x), 3) for x in c.find("timeSpan").get("values").split()]
        ttcs = [math.inf if x == "NA" else float(x) for x in c.find("TTCSpan").get("values").split()]
        out.append((c.get("ego"), c.get("foe"), times, ttcs))
    return out


def test_uniform_gap_ttc_matches_sumo_ssm(sumo_outputs: tuple[Path, Path]) -> None:
    ssm, fcd = sumo_outputs
    states = _fcd_states(fcd)
    conflicts = _conflicts(ssm)
    # Both vehicles of each pair carry a device: 3 pairs x 2 directions.
    pairs = {(e, f) for e, f, _, _ in conflicts}
    assert pairs >= {("F1", "L1"), ("L1", "F1"), ("F2", "L2"), ("L2", "F2"), ("F3", "L3"), ("L3", "F3")}
    n_finite = n_na = 0
    min_seen = math.inf
    for ego, foe, times, ttcs in conflicts:
        assert len(times) == len(ttcs) > 0
        for t, ttc_sumo in zip(times, ttcs, strict=True):
            (lane_e, pos_e, v_e), (lane_f, pos_f, v_f) = states[(t, ego)], states[(t, foe)]
            assert lane_e == lane_f
            # Leader = the one ahead; gap = leader rear - follower front.
            (fid, fpos, fv), (lid, lpos, lv) = sorted([(ego, pos_e, v_e), (foe, pos_f, v_f)], key=lambda x: x[1])
            gap = lpos - LENGTHS[VTYPE[lid]] - fpos
            ours = float(gap_ttc(gap, fv, 0.0, fv, lv, 0.0, lv))
            ctx = f"{ego}/{foe} t={t} gap={gap:.4f} vf={fv} vl={lv}"
            if math.isinf(ttc_sumo):
                n_na += 1
                assert math.isinf(ours), ctx
            else:
                n_finite += 1
                min_seen = min(min_seen, ttc_sumo)
                # Outputs carry 6 decimals: gap and speed difference are each off by up
                # to 1e-6, the ssm value by 5e-7; propagate that (x2 for safety).
                dv = fv - lv
                tol = 2.0 * (ttc_sumo * (1e-6 / gap + 1e-6 / dv) + 5e-7)
                assert abs(ours - ttc_sumo) <= tol, ctx
    assert n_finite > 100
    assert n_na > 10  # opening situations are covered too
    assert min_seen < 3.0  # the test covers critical TTCs, not only comfortable ones


def test_ssm_ttc_trajectory_is_not_trivial(sumo_outputs: tuple[Path, Path]) -> None:
    """Sanity: the scenario produces a range of TTC values (not one constant)."""
    ssm, _ = sumo_outputs
    vals = np.array([x for *_, ttcs in _conflicts(ssm) for x in ttcs if math.isfinite(x)])
    assert vals.max() - vals.min() > 2.0
