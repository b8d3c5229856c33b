"""The ecosystem's own tools on our envs, unmodified: Gymnasium wrappers and vector envs, SB3.

Each of these broke before ``info["episode"]`` became ``info["episode_metrics"]`` (the key the
standard episode wrappers own) and ``info["scs"]`` kept one type in every step.
"""

from __future__ import annotations

import json

import gymnasium
import numpy as np
import pytest
from gymnasium.wrappers import FlattenObservation, RecordEpisodeStatistics, TimeLimit

import ttc_sumo  # noqa: F401  (registers ttc_sumo/RampMerge-v0)
from ttc_sumo.road.scenario import load_scenario

pytestmark = pytest.mark.sumo

ENV_ID = "ttc_sumo/RampMerge-v0"


def _make(obs: str = "ttc", safety: str = "scs", **kw) -> gymnasium.Env:
    return gymnasium.make(ENV_ID, scenario="single", obs=obs, safety=safety, **kw)


def test_registered_time_limit_is_the_single_scenarios():
    s = load_scenario("single")
    assert gymnasium.spec(ENV_ID).max_episode_steps == round(s.time_limit / s.decision_period)


def test_standard_wrappers_run_whole_episodes():
    env = RecordEpisodeStatistics(TimeLimit(FlattenObservation(_make(render_mode="rgb_array")), 50))
    try:
        assert env.metadata["render_fps"] == 1.0  # one frame per decision
        for seed in (0, 1):
            obs, info = env.reset(seed=seed)
            assert obs.shape == (90,) and env.observation_space.contains(obs)
            frame = env.render()
            assert frame.ndim == 3 and frame.dtype == np.uint8
            done, steps, total = False, 0, 0.0
            while not done:
                obs, reward, term, trunc, info = env.step(env.action_space.sample())
                assert isinstance(info["scs"], dict)
                steps, total, done = steps + 1, total + reward, term or trunc
            assert info["episode"]["l"] == steps and np.isclose(info["episode"]["r"], total)
            assert info["episode_metrics"]["steps"] == steps
    finally:
        env.close()


def test_record_video_writes_an_episode_video(tmp_path):
    from gymnasium.wrappers import RecordVideo

    out = tmp_path / "videos"
    env = RecordVideo(_make(render_mode="rgb_array"), str(out), episode_trigger=lambda k: True)
    try:
        for seed in (0, 1):
            env.reset(seed=seed)
            done, steps = False, 0
            while not done:
                _, _, term, trunc, _ = env.step(env.action_space.sample())
                steps, done = steps + 1, term or trunc
    finally:
        env.close()  # writes the last video
    videos = sorted(out.glob("*.mp4"))
    assert [v.name for v in videos] == ["rl-video-episode-0.mp4", "rl-video-episode-1.mp4"]
    assert all(v.stat().st_size > 1000 for v in videos)


@pytest.mark.parametrize("vector", ["AsyncVectorEnv", "SyncVectorEnv"])
def test_vector_envs_merge_infos(vector: str):
    # SyncVectorEnv: both envs in this process, the second on TraCI (tests/envs/test_backends.py)
    envs = getattr(gymnasium.vector, vector)([lambda: _make(safety="shield")] * 2)
    try:
        envs.reset(seed=3)
        ended = 0
        for _ in range(60):
            _, _, term, trunc, infos = envs.step(envs.action_space.sample())
            ended += int(np.sum(term | trunc))
        assert ended >= 2  # whole episodes ended and were auto-reset, infos merged meanwhile
        assert "scs" in infos and "reward_terms" in infos and "action_mask" in infos
    finally:
        envs.close()


@pytest.mark.parametrize("vec", ["dummy", "subproc"])
def test_vanilla_sb3_ppo_learns(vec: str, tmp_path):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    torch.set_num_threads(1)
    if vec == "dummy":
        venv = make_vec_env(_make, n_envs=1, vec_env_cls=DummyVecEnv, monitor_dir=str(tmp_path))
    else:
        venv = make_vec_env(_make, n_envs=2, vec_env_cls=SubprocVecEnv, vec_env_kwargs={"start_method": "spawn"})
    try:
        model = PPO("MlpPolicy", venv, n_steps=48, batch_size=48, n_epochs=1, seed=0, device="cpu")
        model.learn(96)
        assert model.num_timesteps >= 96
        assert len(model.ep_info_buffer) >= 1  # Monitor's info["episode"] reached SB3
    finally:
        venv.close()
    if vec == "dummy":
        assert list(tmp_path.glob("*.monitor.csv"))


def test_vanilla_sb3_dqn_learns():
    import torch
    from stable_baselines3 import DQN

    torch.set_num_threads(1)
    env = _make(obs="kinematic", safety="none")
    try:
        model = DQN("MlpPolicy", env, learning_starts=16, buffer_size=200, train_freq=4, seed=0, device="cpu")
        model.learn(64)
        assert model.num_timesteps >= 64
        action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
        assert env.action_space.contains(int(action))
    finally:
        env.close()


def _tiny_env(**kw):
    from tests.helpers import tiny_scenario_dict
    from ttc_sumo.envs.ramp_merge import RampMergeEnv
    from ttc_sumo.road.scenario import scenario_from_dict

    return RampMergeEnv(scenario_from_dict(tiny_scenario_dict()), obs="ttc", safety="scs", **kw)


def test_fixed_agent_set_keeps_every_av_until_all_are_done_together():
    from ttc_sumo.envs.fixed_agents import FixedAgentSet

    env = FixedAgentSet(_tiny_env())
    try:
        obs, _ = env.reset(seed=0)
        names = list(env.possible_agents)
        assert list(obs) == names
        departed: set[str] = set()
        while env.agents:
            live = set(env.unwrapped.agents)
            obs, rewards, terms, truncs, infos = env.step({a: 3 for a in names})  # FASTER: they leave at times
            assert list(obs) == list(rewards) == list(terms) == names
            for a in departed:
                assert not obs[a].any() and rewards[a] == 0.0
            departed |= live - set(env.unwrapped.agents)
            if env.agents:
                assert not any(terms.values()) and not any(truncs.values())
        assert all(t or u for t, u in zip(terms.values(), truncs.values(), strict=True))
        assert all("episode_metrics" in i for i in infos.values())
    finally:
        env.close()


def test_supersuit_vector_envs_in_subprocesses_and_sb3_learn():
    import supersuit as ss
    import torch
    from stable_baselines3 import PPO

    from ttc_sumo.envs.fixed_agents import FixedAgentSet

    torch.set_num_threads(1)
    env = FixedAgentSet(_tiny_env())
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    # two cloudpickled copies in two processes: each must have its own SUMO and temp dir
    venv = ss.concat_vec_envs_v1(venv, 2, num_cpus=2, base_class="stable_baselines3")
    try:
        # no seed=: SB3 would call venv.seed(), which SuperSuit's ProcConcatVec does not have
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, device="cpu")
        model.learn(256)
        assert model.num_timesteps >= 256
    finally:
        venv.close()
        env.close()


def test_a_pickled_copy_is_an_independent_env():
    import pickle

    env = _tiny_env()
    env.reset(seed=0)
    blob = pickle.dumps(env)
    env.close()  # deletes the original's temporary directory and stops its SUMO
    copy = pickle.loads(blob)
    try:
        assert copy._tmp.exists() and copy.config == env.config
        obs, _ = copy.reset(seed=0)
        assert set(obs) == set(copy.possible_agents)
    finally:
        copy.close()


def test_an_unreferenced_env_releases_sumo():
    import gc

    env = _tiny_env()
    env.reset(seed=0)
    del env
    gc.collect()
    other = _tiny_env()  # would be refused as "another SUMO simulation is live"
    try:
        other.reset(seed=0)
    finally:
        other.close()


def test_a_shipped_controller_drives_with_its_own_layer(tmp_path):
    from pathlib import Path

    from ttc_sumo_cli.main import main

    shipped = Path(__file__).resolve().parents[2] / "results" / "controllers" / "simple_ttc_goal_shield.zip"
    out = tmp_path / "m.json"
    assert (
        main(["run", "--scenario", "simple", "--policy", f"ppo:{shipped}", "--episodes", "3", "--json", str(out)]) == 0
    )
    data = json.loads(out.read_text())
    assert (data["obs"], data["safety"]) == ("ttc_goal", "shield")  # from the controller, not from flags
    assert data["mean"]["collisions"] == 0 and data["mean"]["arrivals"] >= 3


def test_every_task_and_method_has_a_shipped_controller_and_the_papers_scs_one_uses_its_scs(tmp_path):
    from pathlib import Path

    from ttc_sumo_cli.main import main

    shipped = Path(__file__).resolve().parents[2] / "results" / "controllers"
    methods = ("kinematic", "ttc", "ttc_scs", "ttc_shield", "ttc_goal_shield", "ttc_sumo")
    expected = {f"{t}_{m}.zip" for t in ("simple", "hard") for m in methods}
    assert expected <= {p.name for p in shipped.glob("*.zip")}
    out = tmp_path / "m.json"
    argv = ["run", "--scenario", "hard", "--policy", f"ppo:{shipped / 'hard_ttc_scs.zip'}", "--episodes", "2"]
    assert main([*argv, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert (data["obs"], data["safety"]) == ("ttc", "scs") and data["mean"]["interventions"] > 0
