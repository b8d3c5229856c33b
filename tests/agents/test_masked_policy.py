"""The masked policy (the preemptive shield in PPO): it never samples a masked action, PPO
re-evaluates its actions with the same mask, and it trains, saves, loads and exports."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from agents.masked_policy import MASKED_LOGIT, MaskedActorCriticPolicy, carries_mask
from ttc_sumo.state.actions import N_ACTIONS

SPACE = spaces.Box(0.0, 1.0, (3 + N_ACTIONS,), dtype=np.float32)


def _policy() -> MaskedActorCriticPolicy:
    th.manual_seed(0)
    return MaskedActorCriticPolicy(SPACE, spaces.Discrete(N_ACTIONS), lr_schedule=lambda _: 1e-3, net_arch=[8])


def _obs(*masks: list[int]) -> th.Tensor:
    return th.tensor([[0.5, 0.2, 0.9, *m] for m in masks], dtype=th.float32)


def test_it_samples_only_admissible_actions_and_all_zero_masks_nothing():
    policy = _policy()
    obs = _obs([0, 1, 0, 0, 1], [0, 0, 0, 0, 0], [0, 0, 0, 1, 0])
    seen: list[set[int]] = [set(), set(), set()]
    for _ in range(200):
        actions, _, log_prob = policy(obs)
        for k, a in enumerate(actions.tolist()):
            seen[k].add(a)
        assert th.isfinite(log_prob).all()
    assert seen[0] == {1, 4} and seen[2] == {3}
    assert seen[1] == set(range(N_ACTIONS))  # nothing admissible: no mask
    # the only admissible action has probability 1; PPO's re-evaluation sees the same
    _, log_prob, entropy = policy.evaluate_actions(obs, th.tensor([1, 0, 3]))
    assert log_prob[2].item() == pytest.approx(0.0, abs=1e-6) and entropy[2].item() == pytest.approx(0.0, abs=1e-6)
    assert log_prob[0].item() > np.log(1e-3)  # one of two, not of five masked to 1e-8
    _, masked_out, _ = policy.evaluate_actions(obs[:1], th.tensor([0]))
    assert masked_out.item() < MASKED_LOGIT / 2
    greedy, _ = policy.predict(obs.numpy(), deterministic=True)
    assert greedy[0] in (1, 4) and greedy[2] == 3


def test_only_mask_observations_get_it():
    assert carries_mask("ttc_goal_mask") and not carries_mask("ttc_goal")


@pytest.mark.sumo
@pytest.mark.slow
def test_training_a_masked_method_and_its_controller(tmp_path):
    from stable_baselines3 import PPO

    from agents.controller import export_controller
    from agents.ppo import PPOPolicy
    from agents.train import train
    from tests.helpers import tiny_train_config
    from ttc_sumo.envs.config import EnvConfig

    cfg = tiny_train_config("single", env=EnvConfig(obs="ttc_goal_mask", safety="shield"), seed=3)
    train(cfg, tmp_path / "run", progress=False)
    model = PPO.load(str(tmp_path / "run" / "model.zip"), device="cpu")
    assert isinstance(model.policy, MaskedActorCriticPolicy)
    ctl = export_controller(tmp_path / "run", tmp_path / "ctl.zip")
    obs = np.full(model.observation_space.shape, 0.3, dtype=np.float32)
    obs[-N_ACTIONS:] = [0, 0, 1, 0, 0]
    for path in (tmp_path / "run" / "model.zip", ctl):
        assert PPOPolicy(path).act({"av_0": obs}) == {"av_0": 2}  # the one admissible action
