"""Experiments on a real local Ray instance (no mocks): the same tables as the local executor,
a killed worker retried, a run that stays failed reported, a run directory the driver cannot see."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest
import ray

from agents import experiment as ex
from agents.ray_executor import RayExecutor, RunNotVisibleError
from ttc_sumo_cli.main import main

pytestmark = [pytest.mark.sumo, pytest.mark.slow]


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _tiny_specs(root: Path, scenario: str) -> list[ex.RunSpec]:
    from tests.conftest import tiny_train_config

    return [
        ex.RunSpec(f"tiny/ttc/seed_{k}", tiny_train_config(scenario, seed=k), root / "tiny" / "ttc" / f"seed_{k}", 2)
        for k in (0, 1)
    ]


def test_ray_writes_the_tables_the_local_executor_writes(local_ray, tmp_path, write_scenario):
    from tests.conftest import tiny_scenario_dict

    scenario = str(write_scenario(tiny_scenario_dict()))
    local, remote = _tiny_specs(tmp_path / "local", scenario), _tiny_specs(tmp_path / "ray", scenario)
    ex.LocalExecutor(2).map(ex.run_training, local)
    executor = RayExecutor(progress=False)
    results = executor.map(ex.run_training, remote)
    assert executor.failed == [] and [r["name"] for r in results] == [s.name for s in remote]
    group = lambda s: s.out.parent.name  # noqa: E731
    assert ex.final_table(remote, group) == ex.final_table(local, group)
    assert ex.tidy_curves(remote, group) == ex.tidy_curves(local, group)
    assert executor.map(ex.run_training, remote)[0]["final"] == results[0]["final"]  # done: skipped


def _first_attempt_hangs(spec: ex.RunSpec) -> dict:
    """Attempt 1 writes its pid and waits to be killed; a later attempt finishes."""
    spec.out.mkdir(parents=True, exist_ok=True)
    attempts = len(list(spec.out.glob("attempt_*")))
    (spec.out / f"attempt_{attempts}").write_text(str(os.getpid()))
    if attempts == 0:
        time.sleep(120)
    result = {"name": spec.name, "final": {"arrivals": 1.0}}
    (spec.out / "done.json").write_text(json.dumps(result))
    return result


def _kill_first_attempt(out: Path) -> None:
    deadline = time.time() + 60
    while time.time() < deadline and not (out / "attempt_0").exists():
        time.sleep(0.05)
    time.sleep(0.2)
    os.kill(int((out / "attempt_0").read_text()), signal.SIGKILL)


@pytest.mark.parametrize("retries", [1, 0])
def test_a_killed_worker_is_retried_or_reported_failed(local_ray, tmp_path, retries):
    spec = ex.RunSpec("hang/x/seed_0", ex.TrainConfig(scenario="simple"), tmp_path / "run")
    threading.Thread(target=_kill_first_attempt, args=(spec.out,), daemon=True).start()
    executor = RayExecutor(max_retries=retries, progress=False)
    results = executor.map(_first_attempt_hangs, [spec])
    if retries:
        assert executor.failed == [] and results[0]["final"] == {"arrivals": 1.0}
        assert len(list(spec.out.glob("attempt_*"))) == 2
    else:
        assert results == [] and [name for name, _ in executor.failed] == ["hang/x/seed_0"]
        assert "WorkerCrashedError" in executor.failed[0][1]


def _finishes_elsewhere(spec: ex.RunSpec) -> dict:
    return {"name": spec.name, "final": {}}  # writes nothing the driver could read


def test_a_run_directory_the_driver_cannot_see_is_an_error(local_ray, tmp_path):
    spec = ex.RunSpec("x/y/seed_0", ex.TrainConfig(scenario="simple"), tmp_path / "nowhere")
    with pytest.raises(RunNotVisibleError, match="shared by every node"):
        RayExecutor(progress=False).map(_finishes_elsewhere, [spec])


def test_ray_flags_need_the_ray_executor(tmp_path, capsys):
    code = main(["experiment", "ablation", "--task", "simple", "--ray-address", "auto", "--runs", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err == "ttc-sumo: error: --ray-address configures the Ray executor: add --executor ray"


def test_ray_worker_actors_train_exactly_like_worker_processes(local_ray, tmp_path, write_scenario):
    import torch
    from stable_baselines3.common.save_util import load_from_zip_file

    from agents.train import train
    from tests.conftest import tiny_scenario_dict, tiny_train_config

    cfg = tiny_train_config(str(write_scenario(tiny_scenario_dict())), timesteps=128, n_workers=2)
    procs = train(cfg, tmp_path / "processes", progress=False)
    actors = train(cfg.model_copy(update={"worker_backend": "ray"}), tmp_path / "actors", progress=False)
    for name in ("train_episodes.csv", "metrics.csv"):  # the same rollouts and evaluations
        assert (tmp_path / "actors" / name).read_text() == (tmp_path / "processes" / name).read_text()
    a, b = load_from_zip_file(actors)[1]["policy"], load_from_zip_file(procs)[1]["policy"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)  # and the same update
