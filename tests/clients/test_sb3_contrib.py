"""sb3-contrib's RecurrentPPO on the Gymnasium view (docs/clients.md#sb3-contrib): 256 steps on the real SUMO."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("sb3_contrib")

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from sb3_contrib import RecurrentPPO  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402

import ttc_sumo  # noqa: E402, F401  (registers ttc_sumo/RampMerge-v0)

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

STEPS = 256


def make() -> gym.Env:
    return gym.make("ttc_sumo/RampMerge-v0", scenario="single", obs="ttc", safety="shield")


def test_recurrent_ppo_learns_and_evaluates():
    torch.set_num_threads(1)
    env = make()
    model = RecurrentPPO(
        "MlpLstmPolicy",
        env,
        n_steps=128,
        batch_size=64,
        n_epochs=2,
        policy_kwargs={"lstm_hidden_size": 32, "net_arch": [32]},
        seed=0,
    )
    model.learn(STEPS)
    logged = dict(model.logger.name_to_value)
    # a second env in the process (TraCI) for the evaluation, as an EvalCallback would make
    eval_env = Monitor(make())
    rewards, lengths = evaluate_policy(model, eval_env, n_eval_episodes=2, return_episode_rewards=True)
    env.close()
    eval_env.close()

    assert model.num_timesteps == STEPS
    assert logged["train/n_updates"] == 2 * STEPS // 128  # n_epochs per rollout
    assert np.isfinite(logged["train/loss"]) and np.isfinite(logged["train/value_loss"])
    assert len(rewards) == 2 and all(0 < n <= 60 for n in lengths)


def test_maskable_ppo_samples_only_what_the_shield_keeps():
    from sb3_contrib import MaskablePPO
    from sb3_contrib.common.maskable.evaluation import evaluate_policy as evaluate_masked

    torch.set_num_threads(1)
    env = make()
    model = MaskablePPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, policy_kwargs={"net_arch": [32]})
    model.learn(STEPS)
    eval_env = Monitor(make())
    obs, _ = eval_env.reset(seed=4)
    kept = total = 0
    done = False
    while not done:
        mask = eval_env.unwrapped.action_masks()
        action, _ = model.predict(obs, action_masks=mask, deterministic=False)
        assert mask[int(action)]  # never an action the shield would not keep
        obs, _, term, trunc, info = eval_env.step(action)
        kept += 1 - info["scs"]["replaced"]
        total += 1
        done = term or trunc
    rewards, _ = evaluate_masked(model, eval_env, n_eval_episodes=1, return_episode_rewards=True)
    env.close()
    eval_env.close()
    assert model.num_timesteps == STEPS and len(rewards) == 1
    assert kept >= 0.9 * total  # the shield keeps what the mask allows (it may still need a broadcast plan)
