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
from ttc_sumo.envs.infos import OUTCOMES

pytestmark = [pytest.mark.sumo, pytest.mark.slow]


@pytest.fixture(scope="module")
def local_ray():
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)  # never another Ray
    yield
    ray.shutdown()


def test_without_an_address_ray_is_our_own_even_beside_another_cluster(monkeypatch):
    from agents.ray_cluster import start_ray

    # what a running cluster of someone else's looks like to ray.init(): an address to join
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:1")
    started, ours = start_ray(None, num_cpus=1)
    try:
        assert ours and started.get(started.remote(lambda: 42).remote()) == 42
    finally:
        started.shutdown()


def test_ray_writes_the_tables_the_local_executor_writes(local_ray, tmp_path, write_scenario):
    from tests.helpers import tiny_run_specs, tiny_scenario_dict

    scenario = str(write_scenario(tiny_scenario_dict()))
    local, remote = tiny_run_specs(tmp_path / "local", scenario), tiny_run_specs(tmp_path / "ray", scenario)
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


def test_ray_worker_actors_train_exactly_like_worker_processes(local_ray, tmp_path, write_scenario):
    import torch
    from stable_baselines3.common.save_util import load_from_zip_file

    from agents.train import train
    from tests.helpers import tiny_scenario_dict, tiny_train_config

    cfg = tiny_train_config(str(write_scenario(tiny_scenario_dict())), timesteps=128, n_workers=2)
    procs = train(cfg, tmp_path / "processes", progress=False)
    actors = train(cfg.model_copy(update={"worker_backend": "ray"}), tmp_path / "actors", progress=False)
    for name in ("train_episodes.csv", "metrics.csv"):  # the same rollouts and evaluations
        assert (tmp_path / "actors" / name).read_text() == (tmp_path / "processes" / name).read_text()
    a, b = load_from_zip_file(actors)[1]["policy"], load_from_zip_file(procs)[1]["policy"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)  # and the same update


def test_rllib_trains_one_shared_policy_iteration_on_our_env(local_ray):
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    from ttc_sumo.envs.rllib import RLlibRampMerge, shared_policy_mapping

    register_env("ttc_sumo_test", lambda cfg: RLlibRampMerge(**cfg))
    config = (
        PPOConfig()
        .environment("ttc_sumo_test", env_config={"scenario": "simple", "obs": "ttc", "safety": "scs"})
        .env_runners(num_env_runners=0, num_envs_per_env_runner=1)  # the driver's runner: one SUMO here
        .multi_agent(policies={"shared"}, policy_mapping_fn=shared_policy_mapping)
        .training(train_batch_size_per_learner=256, minibatch_size=64, num_epochs=1)
    )
    algo = config.build_algo()
    try:
        result = algo.train()
    finally:
        algo.stop()
    runners = result["env_runners"]
    assert result["num_env_steps_sampled_lifetime"] >= 256 and runners["num_episodes"] >= 1
    assert set(runners["module_episode_returns_mean"]) == {"shared"}  # every AV used the one policy


def test_rllib_adapter_ends_the_episode_when_some_avs_terminate_as_the_rest_are_truncated():
    from tests.helpers import tiny_scenario_dict
    from ttc_sumo.envs.rllib import RLlibRampMerge
    from ttc_sumo.road.scenario import scenario_from_dict

    # the ramp AV, ~70 m before the barrier at 20 m/s (10 m of on-ramp left + the 60 m lane), hits
    # it in the 4th decision (3.5 s), the one at whose end the main AV is truncated (4 s limit)
    sc = scenario_from_dict(
        tiny_scenario_dict(time_limit=4.0, autonomous={"main": 1, "ramp": 1}, environmental={"main": 0, "ramp": 0})
    )
    placements = [
        {"kind": "av", "origin": "main", "lane": 0, "pos": 20.0, "speed": 20.0},
        {"kind": "av", "origin": "ramp", "lane": 0, "pos": 70.0, "speed": 20.0},
    ]
    env = RLlibRampMerge(scenario=sc, obs="ttc")
    try:
        obs, _ = env.reset(seed=0, options={"placements": placements})
        assert all(o.shape == (90,) for o in obs.values()) and env.observation_spaces["av_0"].shape == (90,)
        for _ in range(4):
            obs, rewards, terms, truncs, infos = env.step({a: 1 for a in env.agents})  # IDLE
        assert (
            not env.agents
            and OUTCOMES[infos["av_1"]["outcome"]] == "crashed"
            and OUTCOMES[infos["av_0"]["outcome"]] == "timeout"
        )
        # RLlib's ParallelPettingZooEnv sets neither __all__ here (not all terminated, not all
        # truncated) and steps an env with no AVs; the adapter ends the episode
        assert truncs["__all__"] and not terms["__all__"] and terms["av_1"] and truncs["av_0"]
        assert env.render("rgb_array") is None  # a mode is accepted; the env's render_mode decides
    finally:
        env.close()
