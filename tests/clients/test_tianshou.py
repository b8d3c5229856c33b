"""Tianshou's DQN on the Gymnasium view (docs/clients.md#tianshou): 300 steps on the real SUMO.

Its replay buffer stacks every step's ``info`` into arrays: the fixed numeric schema
(docs/env.md#infos) stacks, nested dicts and the last step's ``episode_metrics`` included.
"""

from __future__ import annotations

import numpy as np
import pytest

ts = pytest.importorskip("tianshou")

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from tianshou.algorithm import DQN  # noqa: E402
from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy  # noqa: E402
from tianshou.algorithm.optim import AdamOptimizerFactory  # noqa: E402
from tianshou.data import CollectStats  # noqa: E402
from tianshou.trainer import OffPolicyTrainerParams  # noqa: E402
from tianshou.utils.net.common import Net  # noqa: E402
from tianshou.utils.space_info import SpaceInfo  # noqa: E402

import ttc_sumo  # noqa: E402, F401  (registers ttc_sumo/RampMerge-v0)

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

STEPS = 300


def make() -> gym.Env:
    return gym.make("ttc_sumo/RampMerge-v0", scenario="single", obs="ttc", safety="shield")


def test_dqn_trains_and_the_buffer_stacks_the_infos():
    torch.set_num_threads(1)
    # two training envs and a test env in one process: the first runs libsumo, the others TraCI
    training_envs = ts.env.DummyVectorEnv([make for _ in range(2)])
    test_envs = ts.env.DummyVectorEnv([make])
    env = make()
    space_info = SpaceInfo.from_env(env)
    net = Net(
        state_shape=space_info.observation_info.obs_shape,
        action_shape=space_info.action_info.action_shape,
        hidden_sizes=[64],
    )
    policy = DiscreteQLearningPolicy(model=net, action_space=env.action_space, eps_training=0.1, eps_inference=0.05)
    algorithm = DQN(
        policy=policy, optim=AdamOptimizerFactory(lr=1e-3), gamma=0.9, n_step_return_horizon=3, target_update_freq=50
    )
    buffer = ts.data.VectorReplayBuffer(1000, len(training_envs))
    training_collector = ts.data.Collector[CollectStats](algorithm, training_envs, buffer, exploration_noise=True)
    test_collector = ts.data.Collector[CollectStats](algorithm, test_envs, exploration_noise=True)
    result = algorithm.run_training(
        OffPolicyTrainerParams(
            training_collector=training_collector,
            test_collector=test_collector,
            max_epochs=1,
            epoch_num_steps=STEPS,
            collection_step_num_env_steps=10,
            test_step_num_episodes=1,
            batch_size=32,
            update_step_num_gradient_steps_per_sample=0.1,
            test_in_training=False,
            show_progress=False,
        )
    )
    for e in (env, training_envs, test_envs):
        e.close()

    assert result.train_step == STEPS and result.update_step == STEPS // 10
    assert result.train_episode >= 2 and result.test_episode >= 1  # episodes end within 60 decisions
    assert np.isfinite(result.best_reward)
    assert len(buffer) == STEPS
    info = buffer.info[:STEPS]
    assert info.outcome.dtype == np.int64 and set(np.unique(info.outcome)) <= {0, 1, 2, 3, 4}
    assert info.scs.ttc_after.dtype == np.float64 and info.reward_terms.speed.shape == (STEPS,)
    # the last step's episode_metrics: stacked too (zeros on the other steps)
    assert info.episode_metrics.steps.dtype == np.int64 and (info.episode_metrics.steps > 0).sum() >= 2
