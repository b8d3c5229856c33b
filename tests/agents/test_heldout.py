"""The held-out evaluation suite: its seeds apart from every other stream, its statistics by hand,
its provenance, and the CLI on a few real episodes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents import heldout, statistics
from agents.experiment import FINAL_EVAL_SEED_OFFSET
from agents.provenance import provenance
from agents.train import EVAL_SEED_OFFSET
from agents.train_config import MAX_RUN_SEED, TrainConfig
from ttc_sumo_cli.main import main


def test_the_suite_is_seeded_apart_from_every_training_and_evaluation_stream():
    assert heldout.check_disjoint(MAX_RUN_SEED)
    assert not heldout.check_disjoint(heldout.HELDOUT_SEED)  # the check can fail
    # the highest seed a run may use in each stream, with 10 million episodes per stream
    top = MAX_RUN_SEED - 1 + 10_000_000 - 1
    assert max(top, top + EVAL_SEED_OFFSET, top + FINAL_EVAL_SEED_OFFSET) < heldout.HELDOUT_SEED
    assert 7_000_000 + heldout.MAX_EPISODES < heldout.HELDOUT_SEED  # the stress suite's seeds
    assert heldout.HELDOUT_SEED + heldout.MAX_EPISODES < 2**31  # SUMO's --seed is an int
    TrainConfig(scenario="simple", seed=MAX_RUN_SEED - 1)
    with pytest.raises(ValueError, match="seed"):
        TrainConfig(scenario="simple", seed=MAX_RUN_SEED)
    seeds = [t.seed for t in heldout.tasks("hard", "random", "{}", "shield", 120)]
    assert seeds == [heldout.HELDOUT_SEED, heldout.HELDOUT_SEED + 50, heldout.HELDOUT_SEED + 100]
    with pytest.raises(ValueError, match="--episodes 0"):
        heldout.tasks("hard", "random", "{}", "shield", 0)


def test_intervals_by_hand():
    # two runs, each constant: the run-level spread is all there is
    assert statistics.hierarchical_interval([np.ones(3), np.full(3, 3.0)]) == (2.0, 1.0, 3.0)
    # one run: the plain bootstrap of its episodes
    one = np.array([0.0, 1.0] * 50)
    assert statistics.hierarchical_interval([one]) == statistics.mean_interval(one)
    # five runs of different means: wider than the pooled episodes' interval, which ignores runs
    rng = np.random.default_rng(1)
    runs = [rng.normal(mu, 1.0, 100) for mu in (0.0, 0.5, 1.0, 1.5, 2.0)]
    m, lo, hi = statistics.hierarchical_interval(runs)
    _, plo, phi = statistics.mean_interval(np.concatenate(runs))
    assert m == pytest.approx(np.mean([r.mean() for r in runs])) and hi - lo > 2 * (phi - plo)
    # paired: only common seeds count; a constant difference has a zero-width interval
    assert statistics.paired_difference({1: 2.0, 2: 3.0, 3: 4.0}, {1: 1.0, 2: 2.0, 3: 3.0, 9: 7.0}) == (
        3,
        1.0,
        1.0,
        1.0,
    )
    assert statistics.paired_difference({1: 1.0}, {2: 1.0})[0] == 0


def test_probability_of_improvement_by_hand():
    def runs(*scores: float) -> list[np.ndarray]:  # a run scoring x on every one of 3 episodes
        return [np.full(3, x) for x in scores]

    # scores 1, 2, 3 against 2, 2: the pairs give 0, 0, 1/2, 1/2, 1, 1 -> 1/2
    assert statistics.probability_of_improvement(runs(1, 2, 3), runs(2, 2))[0] == 0.5
    assert statistics.probability_of_improvement(runs(3, 4), runs(1, 2)) == (1.0, 1.0, 1.0)
    assert statistics.probability_of_improvement(runs(1), runs(3, 4)) == (0.0, 0.0, 0.0)
    p, lo, hi = statistics.probability_of_improvement(runs(1, 2, 3), runs(2, 2))
    assert 0.0 <= lo < p < hi <= 1.0
    # episodes shared by both sides: a run better on the same episodes keeps winning whatever is drawn
    hard_and_easy = np.array([0.0, 4.0, 0.0, 4.0])
    assert statistics.probability_of_improvement([hard_and_easy + 0.1], [hard_and_easy]) == (1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="same episodes: 3 against 4"):
        statistics.probability_of_improvement(runs(1), [np.zeros(4)])


def test_paired_runs_difference_by_hand():
    # one run each, a constant 0.5 apart on episodes that differ wildly: pairing cancels them
    hard_and_easy = np.array([0.0, 10.0, 3.0, 7.0])
    assert statistics.paired_runs_difference([hard_and_easy + 0.5], [hard_and_easy]) == (0.5, 0.5, 0.5)
    # two constant runs at 1 and 3 against one at 2: drawing both runs 0 (or both 1) has
    # probability 1/4, beyond the 2.5 % tails, so the interval is [-1, +1] around 0
    assert statistics.paired_runs_difference([np.ones(4), np.full(4, 3.0)], [np.full(4, 2.0)]) == (0.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="same episodes: 3 against 4"):
        statistics.paired_runs_difference([np.ones(3)], [np.ones(4)])


def test_where_a_new_run_lands_by_hand():
    # ten runs with means 10..19, episodes at mean -+ 20: between-run variance 55/6 = 9.1667,
    # within-run variance 400 * 100/99; a new run's mean over 100 episodes: 14.5 +- t(9) * sqrt(
    # 9.1667 * 1.1 + 4.0404) = 14.5 +- 2.2622 * 3.7582 = 14.5 +- 8.502
    runs = [np.array([m - 20.0, m + 20.0] * 50) for m in range(10, 20)]
    lo, hi = statistics.run_prediction_interval(runs, 100)
    assert (lo, hi) == (pytest.approx(14.5 - 8.502, abs=1e-3), pytest.approx(14.5 + 8.502, abs=1e-3))
    # more new episodes, less of their noise; the spread between runs stays
    lo2, hi2 = statistics.run_prediction_interval(runs, 10_000)
    assert hi2 - lo2 == pytest.approx(2 * 2.2622 * (9.1667 * 1.1 + 404.04 / 10_000) ** 0.5, abs=1e-2)
    # wider than the range of the runs' means a bootstrap over them would stay in
    assert lo < 10 and hi > 19
    # a mean cannot leave the range of the episodes: constant runs at 1 and 3 (t(1) = 12.7) -> [1, 3]
    assert statistics.run_prediction_interval([np.ones(5), np.full(5, 3.0)], 100) == (1.0, 3.0)
    # one run: nothing to say about the spread between runs
    assert all(np.isnan(statistics.run_prediction_interval([np.array([0.0, 1.0] * 50)], 100)))


def test_student_t_quantiles_match_the_tables():
    # two-sided 95 % critical values of the printed tables
    for df, t in ((1, 12.7062), (2, 4.3027), (4, 2.7764), (9, 2.2622), (30, 2.0423), (120, 1.9799)):
        assert statistics.student_t_quantile(0.975, df) == pytest.approx(t, abs=1e-4)
    assert statistics.student_t_quantile(0.95, 9) == pytest.approx(1.8331, abs=1e-4)
    with pytest.raises(ValueError, match="df >= 1"):
        statistics.student_t_quantile(0.975, 0)


def test_provenance_names_the_code_and_the_libraries():
    p = provenance(0.0, ["ttc-sumo", "heldout", "--out", "a b"])
    assert p["command"] == "ttc-sumo heldout --out 'a b'"
    assert len(p["commit"]) == 40 and isinstance(p["dirty"], bool)  # the tests run in a checkout
    assert p["libraries"]["eclipse-sumo"] and p["libraries"]["torch"].startswith("2.")
    assert p["machine"]["cpus"] >= 1 and p["machine"]["cpu"] and p["wall_s"] > 0


@pytest.mark.sumo
def test_the_cli_evaluates_on_the_suite_resumes_and_pairs(tmp_path, capsys):
    a, b = tmp_path / "random", tmp_path / "idle"
    common = ["heldout", "--scenario", "single", "--safety", "shield", "--episodes", "3", "--workers", "1"]
    assert main([*common, "--policy", "random", "--out", str(a)]) == 0
    assert main([*common, "--policy", "idle", "--out", str(b), "--against", str(a)]) == 0
    out = capsys.readouterr().out
    assert "3 held-out episodes" in out and "paired difference" in out
    s = json.loads((b / "summary.json").read_text())
    assert s["episodes"] == 3 and s["config"]["safety"] == "shield" and s["suite_seed"] == heldout.HELDOUT_SEED
    assert s["crashed_avs"]["total"] == 0 and s["crashed_avs"]["av_episodes"] == 3
    assert s["against"]["paired"]["arrivals"]["pairs"] == 3
    assert s["provenance"]["command"] == f"ttc-sumo {' '.join(common)} --policy idle --out {b} --against {a}"
    before = [(a / f).read_text() for f in ("episodes.csv", "summary.json")]
    assert main([*common, "--policy", "random", "--out", str(a)]) == 0  # resumed: nothing to run, nothing rewritten
    assert [(a / f).read_text() for f in ("episodes.csv", "summary.json")] == before
    first = s["provenance"]
    assert main([*common, "--policy", "idle", "--out", str(b), "--against", str(a)]) == 0  # paired anew, no episode
    again = json.loads((b / "summary.json").read_text())
    assert again["episodes_provenance"] == first and again["provenance"]["started"] >= first["started"]
    assert main([*common, "--policy", "random", "--out", str(a), "--against", str(tmp_path)]) == 2
    assert "--against" in capsys.readouterr().err
