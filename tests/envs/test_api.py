"""The PettingZoo and Gymnasium APIs on the real SUMO (the CLI's tests are in tests/cli)."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import ttc_sumo  # noqa: F401  (registers ttc_sumo/RampMerge-v0)

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize(("obs", "safety"), [("kinematic", "none"), ("ttc", "scs")])
def test_parallel_api(make_env, obs, safety):
    env = make_env("simple", obs=obs, safety=safety)
    parallel_api_test(env, num_cycles=200)


_PLAIN_CHECK_ENV = """
import warnings, gymnasium
from gymnasium.utils.env_checker import check_env
import ttc_sumo
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    env = gymnasium.make("ttc_sumo/RampMerge-v0", scenario="single", obs="ttc", safety="scs")
    check_env(env.unwrapped)  # no flags: it also builds an env per render mode (human: sumo-gui)
    env.close()
print("warnings:", [str(w.message) for w in caught])
"""


@pytest.mark.gui
def test_plain_check_env_passes_with_a_display():
    from tests.helpers import xvfb_run

    cmd = [xvfb_run(), "-a", "--server-args", "-screen 0 1280x720x24 -nolisten tcp"]
    out = subprocess.run([*cmd, sys.executable, "-c", _PLAIN_CHECK_ENV], capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "warnings: []"


def test_gymnasium_make_and_check_env():
    env = gymnasium.make("ttc_sumo/RampMerge-v0", scenario="single")
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=1)
        assert env.observation_space.contains(obs)
        obs, reward, term, trunc, info = env.step(1)
        assert set(info["reward_terms"]) == {"collision", "arrival", "speed", "lane_change", "missed", "intervention"}
    finally:
        env.close()


def test_gymnasium_view_refuses_multi_av_scenarios():
    with pytest.raises(ValueError, match="exactly one"):
        gymnasium.make("ttc_sumo/RampMerge-v0", scenario="simple")


def test_scs_brake_without_the_scs_is_refused():
    from agents.train import TrainConfig
    from ttc_sumo.envs.ramp_merge import RampMergeEnv

    with pytest.raises(ValueError, match="scs\n  Extra inputs are not permitted"):
        RampMergeEnv("simple", obs="ttc", scs=True)  # one spelling: safety="scs"
    with pytest.raises(ValueError, match="scs_brake extends the safety check"):
        TrainConfig(scs=False, scs_brake=True)  # the flat keys of old config.json files


def test_layers_point_down():
    # the env package alone: neither the training package nor the CLI comes with it
    code = (
        "import sys, ttc_sumo, ttc_sumo.envs.ramp_merge, ttc_sumo.envs.gym_env, ttc_sumo.safety.shield;"
        "import ttc_sumo.envs.trace;"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('agents', 'ttc_sumo_cli'));"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_ray_is_imported_only_by_the_ray_executor():
    code = (
        "import sys, ttc_sumo.envs.ramp_merge, agents, agents.experiment, agents.train, ttc_sumo_cli.main;"
        "assert 'ray' not in sys.modules, 'ray imported';"
        "import agents.ray_executor; assert 'ray' not in sys.modules, 'ray imported by the module'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
