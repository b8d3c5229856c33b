"""More than one env per process: the first holds libsumo, any further one runs SUMO over TraCI
(``ttc_sumo.sim.simulation``), with the same episodes bit for bit."""

from __future__ import annotations

import signal
import subprocess

import numpy as np
import pytest

import ttc_sumo  # noqa: F401  (registers ttc_sumo/RampMerge-v0)
from ttc_sumo.envs.ramp_merge import RampMergeEnv
from ttc_sumo.sim.errors import SimulationError

pytestmark = pytest.mark.sumo


def _canon(x):
    """Infos and observations as plain, exactly comparable values."""
    if isinstance(x, dict):
        return {k: _canon(v) for k, v in sorted(x.items())}
    if isinstance(x, np.ndarray):
        return (x.dtype.str, x.shape, x.tobytes())
    if isinstance(x, (list, tuple)):
        return [_canon(v) for v in x]
    return x


def _step_both(a: RampMergeEnv, b: RampMergeEnv, seed: int) -> int:
    """Run ``a`` and ``b`` interleaved, step for step, on the same actions; assert every output
    is identical; return the number of crashed AVs."""
    rng = np.random.default_rng(seed)
    assert _canon(a.reset(seed=seed)) == _canon(b.reset(seed=seed))
    while a.agents:
        assert a.agents == b.agents
        actions = {ag: int(rng.integers(5)) for ag in a.agents}
        out_a, out_b = a.step(actions), b.step(actions)
        assert _canon(out_a) == _canon(out_b)
    assert not b.agents
    return int(next(iter(out_a[4].values()))["episode_metrics"]["collisions"])


@pytest.mark.parametrize(("safety", "reset"), [("none", "reload"), ("shield", "fast")])
def test_a_second_env_runs_on_traci_with_the_same_episodes(make_env, safety, reset):
    first = make_env("hard", obs="ttc_goal", safety=safety, reset=reset)
    second = make_env("hard", obs="ttc_goal", safety=safety, reset=reset)
    crashed = sum(_step_both(first, second, seed) for seed in (3, 4))
    assert (first.sim.uses, second.sim.uses) == ("libsumo", "traci")
    if safety == "none":
        assert crashed > 0  # random actions crash: SUMO's collisions reach both envs alike


def test_the_first_env_of_a_process_takes_libsumo_again_once_it_is_free(make_env):
    first = make_env("single")
    first.reset(seed=0)
    second = make_env("single")
    second.reset(seed=0)
    first.close()
    third = make_env("single")
    third.reset(seed=0)
    assert (second.sim.uses, third.sim.uses) == ("traci", "libsumo")
    second.close()
    second.close()  # idempotent
    assert third.step({"av_0": 1})[0]


def test_traci_can_be_asked_for_and_a_wrong_backend_is_named(make_env):
    env = make_env("single", sumo_backend="traci")
    env.reset(seed=0)
    assert env.sim.uses == "traci"
    with pytest.raises(ValueError, match="backend must be one of \\['auto', 'libsumo', 'traci'\\], got 'libsumo2'"):
        RampMergeEnv("single", sumo_backend="libsumo2")


def test_a_traci_sumo_process_is_gone_after_close_and_one_that_hangs_is_killed(make_env, caplog):
    env = make_env("single", sumo_backend="traci")
    env.reset(seed=0)
    proc = env.sim._proc
    assert proc is not None and proc.poll() is None
    env.close()
    assert proc.returncode is not None and env.sim._proc is None
    # a SUMO that does not quit after close (seen: sumo-gui) is killed, not waited on forever
    env.sim._proc = stuck = subprocess.Popen(["sleep", "60"])
    env.sim._reap(timeout=0.2)
    assert stuck.returncode == -signal.SIGKILL and "did not exit 0 s after close: killed" in caplog.text


def test_libsumo_asked_for_takes_sumo_over(make_env):
    first = make_env("single")
    first.reset(seed=0)
    second = make_env("single", sumo_backend="libsumo")
    second.reset(seed=0)
    with pytest.raises(SimulationError, match="another environment"):
        first.step({"av_0": 1})
    first.reset(seed=0)  # "auto": libsumo is held, so it comes back on TraCI and both run
    assert (first.sim.uses, second.sim.uses) == ("traci", "libsumo")
    assert first.step({"av_0": 1})[0] and second.step({"av_0": 1})[0]


def test_pettingzoo_parallel_seed_test_passes():
    from pettingzoo.test import parallel_seed_test

    parallel_seed_test(lambda: RampMergeEnv("simple", obs="ttc", safety="shield"), num_cycles=60)


def test_sb3_dummy_vec_env_of_two_and_an_in_process_eval_callback(tmp_path):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    kw = dict(scenario="single", obs="ttc", safety="shield")
    venv = make_vec_env("ttc_sumo/RampMerge-v0", n_envs=2, env_kwargs=kw)
    eval_env = make_vec_env("ttc_sumo/RampMerge-v0", n_envs=1, env_kwargs=kw)
    try:
        callback = EvalCallback(eval_env, n_eval_episodes=2, eval_freq=48, log_path=str(tmp_path), verbose=0)
        model = PPO("MlpPolicy", venv, n_steps=48, batch_size=48, n_epochs=1, seed=0, device="cpu")
        model.learn(96, callback=callback)
        assert model.num_timesteps >= 96
        assert np.load(tmp_path / "evaluations.npz")["results"].shape == (1, 2)
    finally:
        venv.close()
        eval_env.close()
