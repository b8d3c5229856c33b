"""The stress suite: its variants, its statistics (by hand), a slice of it under the shield, the CLI."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from agents import statistics, stress
from ttc_sumo_cli.main import main


def test_every_variant_is_schema_valid_and_named_once():
    vs = stress.variants()
    names = [v.name for v in vs]
    assert len(names) == len(set(names)) > 50
    for v in vs:
        v.scenario()  # raises ScenarioError naming the field if not
    dense = next(v for v in vs if v.name == "hard/dense_idm").scenario()
    assert dense.environmental.main == 33 and dense.environmental.model == "idm"
    curves = {v.axis for v in vs if v.axis}
    assert curves == {"density", "sigma", "v2v_loss"}


def test_the_curves_start_the_loss_axis_at_the_perfect_channel_and_keep_each_layers_colour(tmp_path):
    vs = stress.select(stress.variants(), ["hard/base", "hard/v2v_loss_*"])
    assert stress._curves(vs)[("hard", "v2v_loss")] == [
        (0.0, "hard/base"),
        (0.1, "hard/v2v_loss_0.1"),
        (0.3, "hard/v2v_loss_0.3"),
        (0.5, "hard/v2v_loss_0.5"),
    ]
    # only the SCS and the shield model a faulty channel: their lines keep the colours of the
    # panels where all four layers are drawn
    summary = [
        {
            "variant": v.name,
            "layer": layer,
            "policy": "random",
            "status": "ok",
            "crashed_per_episode": 1.0,
            "arrivals": 2.0,
            "arrivals_lo": 1.5,
            "arrivals_hi": 2.5,
        }
        for v in vs
        for layer in ("scs", "shield")
    ]
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2)
    stress._panels(
        top, bottom, stress._curves(vs)[("hard", "v2v_loss")], {(s["variant"], s["layer"]): s for s in summary}
    )
    assert [(ln.get_label(), ln.get_color()) for ln in top.get_lines()] == [("scs", "C1"), ("shield", "C3")]
    plt.close(fig)


def test_the_exact_upper_bound_of_a_rate_by_hand():
    # 0 in 4000 AV-episodes: 1 - 0.05 ** (1 / 4000) = 0.0749 %
    assert stress.binomial_upper(0, 4000) == pytest.approx(1 - 0.05 ** (1 / 4000))
    assert 100 * stress.binomial_upper(0, 4000) == pytest.approx(0.0749, abs=1e-4)
    # 1 in 10: the p with P(X <= 1 | 10, p) = 0.05 is 0.3942 (Clopper-Pearson, one-sided)
    p = stress.binomial_upper(1, 10)
    assert p == pytest.approx(0.3942, abs=1e-4)
    assert (1 - p) ** 10 + 10 * p * (1 - p) ** 9 == pytest.approx(0.05, abs=1e-9)
    assert stress.binomial_upper(10, 10) == 1.0
    assert [statistics.percent(r) for r in (0.0075, 0.052, 0.155, 1.0)] == ["0.75 %", "5.2 %", "16 %", "100 %"]


def test_the_bootstrap_interval_of_a_mean():
    assert stress.mean_interval(np.full(20, 3.0)) == (3.0, 3.0, 3.0)
    m, lo, hi = stress.mean_interval(np.array([0.0, 1.0] * 50))
    assert m == 0.5 and 0.38 < lo < 0.5 < hi < 0.62
    assert all(math.isnan(x) for x in stress.mean_interval(np.zeros(0)))


def test_long_runs_are_cut_into_chunks_that_resume_by_their_first_seed(tmp_path):
    (v,) = [v for v in stress.variants() if v.name == "hard/base"]
    ts = stress.tasks([v], ["shield"], ["random", "sumo"], 2 * stress.CHUNK + 7, 100)
    assert [(t.seed, t.episodes) for t in ts] == [(100, 50), (150, 50), (200, 7)]  # "sumo" wraps nothing
    done = [{"variant": "hard/base", "layer": "shield", "policy": "random", "seed": 150.0 + k, "status": "ok"}
            for k in range(50)]  # fmt: skip
    stress.write_rows(done, tmp_path / "episodes.csv")
    left = stress.pending(ts, stress.read_rows(tmp_path / "episodes.csv"))
    assert [t.seed for t in left] == [100, 200]


@pytest.mark.sumo
@pytest.mark.slow
def test_a_slice_of_the_suite_under_the_shield_keeps_every_av(tmp_path):
    names = ("hard/dense_idm", "hard/av_decel_1", "hard/tight_spawn", "simple/v2v_loss_0.5", "hard/step_0.2")
    vs = [v for v in stress.variants() if v.name in names]
    rows = []
    for task in stress.tasks(vs, ["shield"], ["random"], 2, 7_100_000):
        rows += stress.run_task(task)
    assert len(rows) == 2 * len(names) and all(r["status"] == "ok" for r in rows)
    assert sum(r["collisions"] for r in rows) == 0
    assert sum(r["invariant_violations"] for r in rows) == 0
    n_avs = {v.name: v.scenario().n_avs for v in vs}
    for s in stress.summarise(rows, n_avs):  # 0 in 2 episodes: the bound of 2 n AV-episodes
        assert s["crash_rate_upper95"] == pytest.approx(1 - 0.05 ** (1 / (2 * n_avs[s["variant"]])))


@pytest.mark.sumo
def test_the_cli_lists_runs_and_refuses_a_file_for_its_output(tmp_path, capsys):
    assert main(["stress", "--list", "--variants", "hard/v2v*"]) == 0
    assert "hard/v2v_loss_0.5" in capsys.readouterr().out
    assert main(["stress", "--variants", "nothing*", "--out", str(tmp_path)]) == 2
    assert "--variants: no variant matches nothing*" in capsys.readouterr().err
    assert main(["stress", "--variants", "hard/base", "--episodes", "0", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == "ttc-sumo: error: --episodes 0: must be >= 1\n"
    f = tmp_path / "f"
    f.write_text("")
    assert main(["stress", "--variants", "hard/sigma_0.0", "--out", str(f)]) == 2
    out = tmp_path / "run"
    args = ["stress", "--variants", "hard/sigma_0.0", "--layers", "shield", "--policies", "idle", "--episodes", "1"]
    assert main([*args, "--workers", "1", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} >= {"episodes.csv", "summary.csv", "summary.md", "provenance.json"}
    assert json.loads((out / "provenance.json").read_text())["command"].startswith("ttc-sumo stress --variants")
    rows = stress.read_rows(out / "episodes.csv")
    assert len(rows) == 1 and rows[0]["layer"] == "shield" and rows[0]["collisions"] == 0
    # a second command into the same --out: the first one's rows keep their own AV count (8)
    single = ["stress", "--variants", "single/base", "--layers", "shield", "--policies", "idle", "--episodes", "1"]
    assert main([*single, "--workers", "1", "--out", str(out)]) == 0
    bounds = {r["variant"]: float(r["crash_rate_upper95"]) for r in csv.DictReader((out / "summary.csv").open())}
    assert bounds == pytest.approx({"hard/sigma_0.0": 1 - 0.05 ** (1 / 8), "single/base": 0.95})
    rows = [*stress.read_rows(out / "episodes.csv"), {**rows[0], "variant": "hard/gone"}]
    with pytest.raises(ValueError, match="variants the suite no longer has: hard/gone"):
        stress.write_outputs(rows, [], out)


def test_a_second_run_on_the_same_output_is_refused_while_the_first_writes(tmp_path, capsys):
    import fcntl

    with (tmp_path / ".lock").open("a") as held:  # what a running ttc-sumo stress holds
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        args = ["stress", "--variants", "hard/base", "--episodes", "1", "--out", str(tmp_path)]
        assert main(args) == 2
    assert capsys.readouterr().err == f"ttc-sumo: error: --out {tmp_path}: another ttc-sumo stress is writing there\n"
    assert not (tmp_path / "episodes.csv").exists()
