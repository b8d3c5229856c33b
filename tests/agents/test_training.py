"""Shared-policy PPO: only real AV transitions are trained on; train -> eval -> JSON; resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback

from agents.ppo import SharedPPO
from agents.rollout import Segment, SegmentRolloutBuffer, SharedPolicyCollector, Transition
from agents.train import TrainConfig, train
from agents.workers import EnvPool
from tests.helpers import tiny_scenario_dict
from ttc_sumo_cli.main import main

OBS = spaces.Box(0.0, 1.0, (2,), dtype=np.float32)


def _buffer(n: int, gamma: float = 0.5) -> SegmentRolloutBuffer:
    return SegmentRolloutBuffer(n, OBS, spaces.Discrete(5), device="cpu", gamma=gamma, gae_lambda=1.0)


def _seg(rewards, values, start=0.0):
    return Segment(
        [
            Transition(np.full(2, start + k, np.float32), 1, r, v, -1.0)
            for k, (r, v) in enumerate(zip(rewards, values, strict=True))
        ]
    )


def test_segments_fill_the_buffer_with_bootstrap_only_where_cut():
    buf = _buffer(5, gamma=0.5)
    terminal = _seg([1.0, 2.0], [0.0, 0.0])  # AV that left: no bootstrap
    cut = _seg([1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 8.0])  # only 3 fit: bootstrap from the 4th value
    dropped = _seg([5.0], [0.0])
    assert buf.add_segments([terminal, cut, dropped], gamma=0.5) == 5
    assert buf.full
    np.testing.assert_allclose(buf.rewards[:, 0], [1.0, 2.0, 1.0, 1.0, 1.0 + 0.5 * 8.0])
    np.testing.assert_allclose(buf.episode_starts[:, 0], [1, 0, 1, 0, 0])
    buf.compute_returns_and_advantage(last_values=th.zeros(1), dones=np.ones(1))
    # returns with gamma 0.5, lambda 1: terminal segment 1 + 0.5*2 = 2, 2; cut segment 1+.5+.25*5 ...
    np.testing.assert_allclose(buf.returns[:, 0], [2.0, 2.0, 1 + 0.5 * (1 + 0.5 * 5.0), 1 + 0.5 * 5.0, 5.0])


def _tiny_path(write_scenario, **kw):
    return str(write_scenario(tiny_scenario_dict(**kw)))


class _Counter(BaseCallback):
    """Records ``model.num_timesteps`` at every ``on_step``."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[int] = []

    def _on_step(self) -> bool:
        self.seen.append(self.num_timesteps)
        return True


def _model(obs: str, n: int, collector: SharedPolicyCollector | None = None):
    from agents.ppo import build_model
    from ttc_sumo.envs.config import EnvConfig

    return build_model(
        EnvConfig(obs=obs).observation_space(),
        spaces.Discrete(5),
        transitions_per_update=n,
        batch_size=50,
        learning_rate=1e-3,
        clip_range=0.2,
        n_epochs=1,
        gamma=0.99,
        gae_lambda=0.95,
        ent_coef=0.0,
        net_arch=[16],
        seed=0,
        tensorboard_log=None,
        collector=collector,
    )


def _collect(pool: EnvPool, obs: str, n: int, seed: int):
    """A tiny shared-policy PPO and one collection of ``n`` transitions from ``pool``."""
    collector = SharedPolicyCollector(pool, seed=seed, gamma=0.99)
    model = _model(obs, n, collector)
    counts: list[int] = []

    def on_step(collected: int) -> bool:
        counts.append(collected)
        return True

    collected = collector.collect(model.policy, model.rollout_buffer, n, on_step)
    assert collected.keep_going and collected.transitions == counts[-1] >= n
    assert counts == sorted(set(counts))  # one report per pool step, counting up
    return model, collector


@pytest.mark.sumo
def test_collector_stores_only_real_transitions_of_avs_that_leave(write_scenario):
    path = _tiny_path(write_scenario, autonomous={"main": 2, "ramp": 1}, time_limit=20.0)
    pool = EnvPool({"scenario": path, "obs": "kinematic"}, n_workers=0)
    try:
        model, collector = _collect(pool, "kinematic", 400, seed=5)
        buf = model.rollout_buffer
        assert buf.full and buf.pos == 400
        # a real kinematic observation always has its own row present; a made-up one would be zeros
        assert np.all(buf.observations[:, 0, 0, 0] == 1.0)
        # AVs left (arrived / crashed / missed) in the episodes that finished ...
        assert collector.finished, "no episode finished in 400 transitions"
        lengths = [n for _, n in collector.agent_returns]
        assert len(lengths) >= 3 and len(set(lengths)) > 1  # ... at different times
        # every segment starts fresh; no segment is longer than an episode
        starts = np.flatnonzero(buf.episode_starts[:, 0])
        assert starts[0] == 0
        assert np.diff(np.append(starts, 400)).max() <= 20
    finally:
        pool.close()


@pytest.mark.sumo
def test_collector_stores_a_safety_brake_as_slower(write_scenario):
    from ttc_sumo.state.actions import BRAKE

    path = _tiny_path(
        write_scenario,
        autonomous={"main": 3, "ramp": 0},
        environmental={"main": 2, "ramp": 0},
        obstacles=[{"lane": 0, "position": 60.0}],
        time_limit=20.0,
    )
    pool = EnvPool({"scenario": path, "obs": "ttc", "safety": "scs-brake", "ttc_threshold": 5.0}, n_workers=0)
    executed: list[int] = []
    step = pool.step

    def recording_step(actions):
        results = step(actions)
        executed.extend(info["executed_action"] for r in results.values() for info in r[4].values())
        return results

    pool.step = recording_step
    try:
        model, _ = _collect(pool, "ttc", 300, seed=3)
        assert BRAKE in executed  # the situation does call for the brake ...
        stored = model.rollout_buffer.actions[:, 0].astype(int)
        assert stored.max() < 5 and stored.min() >= 0  # ... but only policy actions are trained on
    finally:
        pool.close()


def test_shared_ppo_without_a_collector_says_how_to_give_one(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.buffers import RolloutBuffer

    model = _model("kinematic", 100)
    assert isinstance(model.rollout_buffer, SegmentRolloutBuffer)
    fix = r"SharedPPO\(\.\.\., collector=.*SharedPPO\.load\(path, env=\.\.\., collector="
    with pytest.raises(RuntimeError, match=fix):
        model.learn(100)
    with pytest.raises(TypeError, match="SegmentRolloutBuffer"):
        SharedPPO("MlpPolicy", model.get_env(), rollout_buffer_class=RolloutBuffer)
    with pytest.raises(TypeError, match="SharedPolicyCollector"):
        model.set_collector(object())
    # a zip that names SB3's own buffer (plain PPO, or saved before SegmentRolloutBuffer) loads with ours
    legacy = PPO("MlpPolicy", model.get_env(), n_steps=64, batch_size=64, device="cpu")
    legacy.save(str(tmp_path / "legacy.zip"))
    loaded = SharedPPO.load(str(tmp_path / "legacy.zip"), env=model.get_env(), device="cpu")
    assert isinstance(loaded.rollout_buffer, SegmentRolloutBuffer) and loaded.collector is None


@pytest.mark.sumo
def test_collector_comes_in_through_the_constructor_and_load(write_scenario, tmp_path):
    """Callbacks see the running count at every on_step; the collector is not saved; load takes it."""
    import zipfile

    path = _tiny_path(write_scenario, time_limit=20.0)
    pool = EnvPool({"scenario": path, "obs": "kinematic"}, n_workers=0)
    try:
        collector = SharedPolicyCollector(pool, seed=1, gamma=0.99)
        model = _model("kinematic", 100, collector)
        cb = _Counter()
        model.learn(100, callback=cb)
        assert cb.seen == sorted(set(cb.seen)) and 0 < cb.seen[0] <= 2  # +1 per running AV (2 in tiny)
        assert cb.seen[-1] == model.num_timesteps >= 100
        zip_path = tmp_path / "model.zip"
        model.save(str(zip_path))
        assert "collector" not in json.loads(zipfile.ZipFile(zip_path).read("data"))
        loaded = SharedPPO.load(str(zip_path), env=model.get_env(), device="cpu", collector=collector)
        assert loaded.collector is collector and isinstance(loaded.rollout_buffer, SegmentRolloutBuffer)
        loaded.learn(100, reset_num_timesteps=False)
        assert loaded.num_timesteps >= model.num_timesteps + 100
        with pytest.raises(RuntimeError, match="collector="):
            SharedPPO.load(str(zip_path), env=model.get_env(), device="cpu").learn(100)
    finally:
        pool.close()


def _cfg(path, **kw):
    base = dict(
        scenario=path,
        env={"obs": "ttc", "safety": "scs"},
        timesteps=512,
        seed=1,
        n_steps=16,
        n_envs=8,
        batch_size=64,
        n_epochs=2,
        net_arch=[32, 32],
        n_workers=0,
        eval_every=256,
        eval_episodes=1,
        checkpoint_every=1,
    )
    base.update(kw)
    return TrainConfig(**base)


@pytest.mark.sumo
@pytest.mark.slow
def test_tiny_train_eval_json_round_trip(write_scenario, tmp_path):
    path = _tiny_path(write_scenario)
    out = tmp_path / "run"
    model = train(_cfg(path, timesteps=600), out)  # not a whole number of updates: 640+
    assert model.exists()
    rows = (out / "metrics.csv").read_text().strip().splitlines()
    assert rows[0].startswith("timesteps,episodes,arrivals,collisions")
    assert [int(r.split(",")[0]) for r in rows[1:]][0] == 0 and len(rows) >= 3
    from stable_baselines3 import PPO

    assert int(rows[-1].split(",")[0]) == PPO.load(str(model)).num_timesteps  # the curve ends at the final model
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["train"]["env"]["obs"] == "ttc" and cfg["scenario"]["name"] == "tiny"
    assert list((out / "tb").rglob("events.out.tfevents*"))
    js = tmp_path / "eval.json"
    assert main(["eval", "--model", str(out), "--episodes", "2", "--json", str(js)]) == 0
    data = json.loads(js.read_text())
    assert data["obs"] == "ttc" and data["scs"] is True and len(data["episodes"]) == 2
    assert data["policy"].startswith("ppo:")
    # the same JSON shape as `ttc-sumo run`
    assert main(["run", "--scenario", path, "--policy", f"ppo:{out}", "--episodes", "1"]) == 0
    # the model file alone carries what it was trained with: copied away from its config.json,
    # run and eval still use its observation and safety layer (the paper's SCS here)
    alone = tmp_path / "elsewhere" / "model.zip"
    alone.parent.mkdir()
    alone.write_bytes(model.read_bytes())
    for argv in (
        ["eval", "--model", str(alone), "--scenario", path],
        ["run", "--scenario", path, "--policy", f"ppo:{alone}"],
    ):
        js = tmp_path / f"{argv[0]}_alone.json"
        assert main([*argv, "--episodes", "1", "--json", str(js)]) == 0
        data = json.loads(js.read_text())
        assert (data["obs"], data["safety"]) == ("ttc", "scs"), argv[0]
    # its controller (actor only) acts as the model does and carries the same config
    from agents.controller import export_controller, is_controller
    from agents.ppo import PPOPolicy

    ctl = export_controller(model, tmp_path / "ctl.zip")
    assert is_controller(ctl) and not is_controller(model) and ctl.stat().st_size < model.stat().st_size / 2
    with pytest.raises(ValueError, match="already a controller"):
        export_controller(ctl, tmp_path / "again.zip")
    rng = np.random.default_rng(0)
    obs = {f"av_{i}": rng.uniform(0, 1, (3, 3, 10)).astype(np.float32) for i in range(500)}
    assert PPOPolicy(ctl).act(obs) == PPOPolicy(model).act(obs)
    js = tmp_path / "ctl.json"
    assert main(["eval", "--model", str(ctl), "--scenario", path, "--episodes", "1", "--json", str(js)]) == 0
    assert (json.loads(js.read_text())["obs"], json.loads(js.read_text())["safety"]) == ("ttc", "scs")
    js = tmp_path / "override.json"
    assert (
        main(
            [
                "run",
                "--scenario",
                path,
                "--policy",
                f"ppo:{alone}",
                "--episodes",
                "1",
                "--safety",
                "shield",
                "--json",
                str(js),
            ]
        )
        == 0
    )
    assert json.loads(js.read_text())["safety"] == "shield"


def _params(model_zip) -> bytes:
    return b"".join(p.detach().numpy().tobytes() for p in SharedPPO.load(str(model_zip)).policy.parameters())


@pytest.mark.sumo
@pytest.mark.slow
def test_a_seed_trains_the_same_model_in_another_process_and_the_run_records_its_session(write_scenario, tmp_path):
    from agents.heldout import _training
    from agents.model_files import model_config

    cfg = _cfg(_tiny_path(write_scenario), seed=4, env={"obs": "ttc_goal", "safety": "shield-yield"})
    here = train(cfg, tmp_path / "here", progress=False)
    code = (
        "import sys; from pathlib import Path; from agents.train import TrainConfig, train; "
        "train(TrainConfig.model_validate_json(sys.argv[1]), Path(sys.argv[2]), progress=False)"
    )
    subprocess.run([sys.executable, "-c", code, cfg.model_dump_json(), str(tmp_path / "there")], check=True)
    assert _params(here) == _params(tmp_path / "there" / "model.zip")  # bit for bit, a fresh interpreter
    other = train(cfg.model_copy(update={"seed": 5}), tmp_path / "other", progress=False)
    assert _params(other) != _params(here)
    [session] = json.loads((tmp_path / "here" / "config.json").read_text())["sessions"]
    assert session["from_timesteps"] == 0 and len(session["commit"]) == 40 and session["cpu"]
    assert model_config(here)["sessions"] == [session]  # the model file carries them
    assert _training(f"ppo:{here}") == {"training": {"seed": 4, "sessions": [session]}}
    assert _training("random") == {}


@pytest.mark.sumo
@pytest.mark.slow
def test_resume_after_an_interrupted_run_continues_the_count(write_scenario, tmp_path):
    path = _tiny_path(write_scenario)
    out = tmp_path / "run"
    common = [
        "--scenario",
        path,
        "--seed",
        "2",
        "--out",
        str(out),
        "--workers",
        "0",
        "--eval-every",
        "100000",
        "--eval-episodes",
        "1",
        "--n-steps",
        "16",
        "--n-envs",
        "8",
        "--checkpoint-every",
        "1",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "ttc_sumo_cli", "train", "--timesteps", "100000", *common],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 90
        while time.time() < deadline and len(list((out / "checkpoints").glob("state_*.json"))) < 2:
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # interrupted: no clean shutdown
        proc.wait()
    states = sorted((out / "checkpoints").glob("state_*.json"))
    assert len(states) >= 2, "the interrupted run wrote no checkpoint"
    done_before = max(json.loads(p.read_text())["num_timesteps"] for p in states)
    assert not (out / "model.zip").exists()

    target = done_before + 256
    assert main(["train", "--timesteps", str(target), "--resume", *common]) == 0
    from stable_baselines3 import PPO

    after = PPO.load(str(out / "model.zip")).num_timesteps
    assert target <= after < target + 128 + 8  # continued from the checkpoint, not from 0
    steps = [int(r.split(",")[0]) for r in (out / "train_episodes.csv").read_text().splitlines()[1:]]
    assert steps == sorted(steps) and steps[-1] > done_before
    first, resumed = json.loads((out / "config.json").read_text())["sessions"]  # the run says it was resumed
    assert (first["from_timesteps"], resumed["from_timesteps"]) == (0, done_before)


@pytest.mark.sumo
@pytest.mark.slow
def test_ctrl_c_saves_a_checkpoint_says_how_to_resume_and_exits_130(write_scenario, tmp_path):
    path = _tiny_path(write_scenario)
    out = tmp_path / "run"
    argv = ["train", "--scenario", path, "--out", str(out), "--timesteps", "100000", "--eval-every", "100000"]
    argv += ["--eval-episodes", "1", "--n-steps", "16", "--n-envs", "8", "--checkpoint-every", "1000"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "ttc_sumo_cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # under a shell's background job SIGINT starts ignored, and Python then never raises
        # KeyboardInterrupt: give the child the default disposition, as a terminal would
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )

    def logged_past_first_update() -> bool:  # the second rollout ended: the first update is done
        log = out / "train_episodes.csv"
        rows = log.read_text().splitlines()[1:] if log.exists() else []
        return any(float(r.split(",")[0]) > 2 * 128 for r in rows if r)  # logged at the rollout ends

    deadline = time.time() + 90
    while time.time() < deadline and not logged_past_first_update():
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "--resume" in err.splitlines()[-1]
    states = list((out / "checkpoints").glob("state_*.json"))
    assert states, "no checkpoint saved at the interrupt (periodic ones are every 1000 updates)"
    assert max(json.loads(p.read_text())["num_timesteps"] for p in states) >= 128


def test_resume_refuses_a_different_config(write_scenario, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    cfg = _cfg("simple")
    (out / "config.json").write_text(json.dumps({"train": cfg.model_dump()}))
    with pytest.raises(ValueError, match=r"options differ .*learning_rate: 0.0005 -> 0.01"):
        train(cfg.model_copy(update={"learning_rate": 1e-2}), out, resume=True)
    other_layer = cfg.model_copy(update={"env": cfg.env.model_copy(update={"safety": "shield"})})
    with pytest.raises(ValueError, match=r"env.safety: 'scs' -> 'shield'"):
        train(other_layer, out, resume=True)
    with pytest.raises(FileExistsError, match="--resume"):
        (out / "model.zip").write_text("x")
        train(cfg, out)


@pytest.mark.sumo
def test_a_run_made_before_the_seed_schemes_resumes_with_its_own(write_scenario, tmp_path):
    out = tmp_path / "run"
    cfg = _cfg(_tiny_path(write_scenario), timesteps=128, eval_every=10_000)
    train(cfg, out, progress=False)
    assert json.loads((out / "config.json").read_text())["train"]["seed_scheme"] == "streams"
    saved = json.loads((out / "config.json").read_text())
    del saved["train"]["seed_scheme"]  # as written before the schemes
    (out / "config.json").write_text(json.dumps(saved))
    train(cfg.model_copy(update={"timesteps": 256}), out, resume=True, progress=False)
    assert json.loads((out / "config.json").read_text())["train"]["seed_scheme"] == "offset"


def test_one_pass_log_probs_match_sb3_evaluate_actions():
    from agents.rollout import _act
    from ttc_sumo.envs.config import EnvConfig

    cfg = TrainConfig(scenario="simple", obs="ttc", net_arch=[32, 32])
    model = cfg.build_model()
    obs = np.stack([EnvConfig(obs="ttc").observation_space().sample() for _ in range(6)])
    actions, values, log_p = _act(model.policy, obs)
    with th.no_grad():
        v, lp, _ = model.policy.evaluate_actions(th.as_tensor(obs), th.as_tensor(actions))
        _, lp_other, _ = model.policy.evaluate_actions(th.as_tensor(obs), th.as_tensor((actions + 1) % 5))
    np.testing.assert_allclose(values, v.numpy().reshape(-1), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(log_p[np.arange(6), actions], lp.numpy(), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(log_p[np.arange(6), (actions + 1) % 5], lp_other.numpy(), rtol=1e-5, atol=1e-6)
