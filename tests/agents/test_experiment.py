"""Experiment runner: resumable (skips done runs), tidy CSV, plots from a small fake CSV."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import pytest

from agents import experiment as ex
from ttc_sumo.envs.metrics import EVAL_FIELDS


def _fake_run(spec: ex.RunSpec, arrivals: float) -> None:
    """The files a finished run leaves: its config, evaluation curve and final evaluation."""
    spec.out.mkdir(parents=True, exist_ok=True)
    (spec.out / "config.json").write_text(json.dumps({"train": spec.config.model_dump()}))
    header = ["timesteps", "episodes", *EVAL_FIELDS]
    jitter = spec.config.seed * 3  # evaluations land a few transitions past the mark
    rows = [header] + [
        [t + jitter, 5, *(arrivals + t / 1e5 if k == "arrivals" else 1.0 for k in EVAL_FIELDS)]
        for t in (0, 15360, 30720)
    ]
    (spec.out / "metrics.csv").write_text("\n".join(",".join(map(str, r)) for r in rows) + "\n")
    final = {k: arrivals for k in ("arrivals", "collisions", "missed", "mean_speed", "interventions")}
    (spec.out / "done.json").write_text(json.dumps({"name": spec.name, "final": final}))


class RecordingExecutor:
    def __init__(self):
        self.ran = []

    def map(self, fn, specs):
        specs = list(specs)
        self.ran += [s.name for s in specs]
        for s in specs:
            _fake_run(s, 2.0)
        return [{} for _ in specs]


def test_ablation_skips_completed_runs_and_writes_csv_and_plots(tmp_path):
    specs = ex.ablation_specs("simple", 2, tmp_path / "runs")
    assert len(specs) == 6 and {s.config.obs for s in specs} == {"kinematic", "ttc"}
    _fake_run(specs[0], 1.0)  # already complete
    executor = RecordingExecutor()
    out = ex.run_ablation("simple", 2, tmp_path / "runs", tmp_path / "results", executor)
    assert specs[0].name not in executor.ran and len(executor.ran) == 5
    lines = out["curves"].read_text().splitlines()
    assert lines[0].startswith("group,seed,timesteps,timesteps_exact,arrivals") and len(lines) == 1 + 6 * 3
    assert {int(line.split(",")[2]) for line in lines[1:]} == {0, 15360, 30720}  # seeds line up
    final = out["final"].read_text().splitlines()
    assert len(final) == 1 + 3
    for metric in ("arrivals", "collisions", "mean_speed"):
        png = tmp_path / "results" / f"ablation_simple_{metric}.png"
        assert png.exists() and png.stat().st_size > 5000
    # a second call has nothing left to do
    executor2 = RecordingExecutor()
    ex.run_ablation("simple", 2, tmp_path / "runs", tmp_path / "results", executor2)
    assert executor2.ran == []


def test_threshold_specs_and_plot(tmp_path):
    specs = ex.threshold_specs([1, 3], tmp_path)
    assert [s.config.ttc_threshold for s in specs] == [1.0, 3.0] and all(s.config.scs for s in specs)
    for s, c in zip(specs, ([0, 1, 2], [0, 0, 1]), strict=True):
        s.out.mkdir(parents=True)
        (s.out / "final_eval.json").write_text(json.dumps({"episodes": [{"collisions": x} for x in c]}))
    png = ex.plot_thresholds(specs, tmp_path / "t.png")
    assert png.stat().st_size > 5000


@pytest.mark.sumo
@pytest.mark.slow
def test_local_executor_runs_a_tiny_training_in_a_subprocess(tmp_path, write_scenario):
    from tests.helpers import tiny_scenario_dict, tiny_train_config

    cfg = tiny_train_config(str(write_scenario(tiny_scenario_dict())))
    spec = ex.RunSpec("tiny", cfg, tmp_path / "tiny", final_eval_episodes=2)
    [result] = ex.LocalExecutor(2).map(ex.run_training, [spec])
    assert ex.is_done(spec) and set(result["final"]) >= {"arrivals", "collisions", "mean_speed"}
    assert ex.run_training(spec) == result  # done: skipped
    final = json.loads((spec.out / "final_eval.json").read_text())
    assert final["seed"] == ex.final_eval_seed(cfg) == ex.HELDOUT_SEED  # the held-out suite's first episodes
    assert final["provenance"]["command"] == "ttc-sumo experiment: run tiny" and final["provenance"]["commit"]


def test_report_only_trains_nothing(tmp_path):
    specs = ex.ablation_specs("hard", 1, tmp_path / "runs")
    _fake_run(specs[0], 2.0)
    out = ex.run_ablation("hard", 1, tmp_path / "runs", tmp_path / "res", ex.ReportOnly())
    assert not ex.is_done(specs[1]) and len(out["final"].read_text().splitlines()) == 2


def test_a_smaller_experiment_never_replaces_a_bigger_table(tmp_path):
    ex.run_ablation("simple", 2, tmp_path / "runs", tmp_path / "results", RecordingExecutor())
    table = tmp_path / "results" / "ablation_simple_final.csv"
    before = table.read_text()
    assert all(r["seeds"] == "2" for r in ex.read_csv(table))
    # a 1-seed smoke run elsewhere, writing to the same results: refused before any training
    executor = RecordingExecutor()
    with pytest.raises(ex.ShrinkingTableError, match=r"kinematic 2 -> 1.*--force"):
        ex.run_ablation("simple", 1, tmp_path / "smoke", tmp_path / "results", executor)
    assert executor.ran == [] and table.read_text() == before
    ex.run_ablation("simple", 1, tmp_path / "smoke", tmp_path / "results", RecordingExecutor(), force=True)
    assert all(r["seeds"] == "1" for r in ex.read_csv(table))


def test_a_report_adds_its_methods_to_the_existing_table(tmp_path):
    ex.run_ablation("hard", 1, tmp_path / "runs", tmp_path / "results", RecordingExecutor())
    curves = tmp_path / "results" / "ablation_hard.csv"
    n_curve_rows = len(ex.read_csv(curves))
    # the new method's runs live in another runs directory: the paper's rows stay
    ex.run_ablation("hard", 1, tmp_path / "new", tmp_path / "results", RecordingExecutor(), methods=("ttc_shield",))
    rows = ex.read_csv(tmp_path / "results" / "ablation_hard_final.csv")
    assert [r["group"] for r in rows] == ["kinematic", "ttc", "ttc_scs", "ttc_shield"]
    assert len(ex.read_csv(curves)) == n_curve_rows + 3
    assert not list((tmp_path / "results").glob(".*.tmp"))  # written atomically, nothing left over


def _sleepy_run(spec: ex.RunSpec) -> dict:
    """A stand-in for a training run that notes whether it started and how it ended."""
    (spec.out / "started").touch()
    try:
        time.sleep(600)  # the test would time out if the driver waited for it
    except KeyboardInterrupt:
        (spec.out / "stopped").touch()  # where a training run saves its checkpoint
        raise
    return {}


def test_ctrl_c_stops_the_running_runs_once_and_starts_no_other(tmp_path):
    specs = []
    for k in range(4):
        out = tmp_path / f"run_{k}"
        out.mkdir()
        specs.append(ex.RunSpec(f"run_{k}", ex.ablation_specs("simple", 1, tmp_path)[0].config, out))

    def ctrl_c_once_two_run() -> None:
        deadline = time.time() + 120
        while time.time() < deadline and len(list(tmp_path.glob("run_*/started"))) < 2:
            time.sleep(0.05)
        time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGINT)

    # a shell's background job starts with SIGINT ignored: give Ctrl-C its usual meaning here
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Thread(target=ctrl_c_once_two_run, daemon=True).start()
        with pytest.raises(KeyboardInterrupt):
            ex.LocalExecutor(2).map(_sleepy_run, specs)
    finally:
        signal.signal(signal.SIGINT, previous)
    started = {p.parent.name for p in tmp_path.glob("run_*/started")}
    stopped = {p.parent.name for p in tmp_path.glob("run_*/stopped")}
    assert len(started) == 2 and stopped == started  # the queued runs never started


def test_a_method_with_reward_terms_trains_on_them_and_evaluates_on_the_task(tmp_path):
    (spec,) = ex.ablation_specs("simple", 1, tmp_path, methods=["ttc_goal_mask_shield_penalty"])
    cfg = spec.config
    assert cfg.env.obs == "ttc_goal_mask" and cfg.env.safety == "shield"
    reward = cfg.env_kwargs()["scenario"].reward
    assert (reward.missed, reward.intervention, reward.arrival) == (-10.0, -0.1, 10.0)  # the rest: the task's
    assert cfg.scenario == "simple"  # evaluations: the task as it is (metrics do not read the reward)
    (plain,) = ex.ablation_specs("simple", 1, tmp_path, methods=["ttc_goal_shield"])
    assert plain.config.reward is None and plain.config.env_kwargs()["scenario"].reward.missed == 0.0


def test_a_curve_band_is_the_95_percent_interval_over_seeds():
    """Two seeds at 1 and 3: the bootstrap means are 1, 2 or 3 (each extreme with probability 1/4,
    beyond the 2.5 % tails), so the band is 1 to 3 around 2; one seed is a point."""
    rows = [
        {"group": "a", "timesteps": 0, "arrivals": 1.0},
        {"group": "a", "timesteps": 0, "arrivals": 3.0},
        {"group": "a", "timesteps": 10, "arrivals": 2.5},
        {"group": "b", "timesteps": 0, "arrivals": 9.0},
    ]
    steps, mean, lo, hi, n = ex._curve(rows, "a", "arrivals")
    assert steps == [0, 10] and n == 2
    assert mean.tolist() == [2.0, 2.5] and lo.tolist() == [1.0, 2.5] and hi.tolist() == [3.0, 2.5]
