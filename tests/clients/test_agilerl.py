"""AgileRL's IPPO on its PettingZoo vector env (docs/clients.md#agilerl): 300 steps and one learn step.

``make_multi_agent_vect_envs`` runs each env in a subprocess (one SUMO over libsumo each). The env
is wrapped twice: :class:`~ttc_sumo.envs.fixed_agents.FixedAgentSet`, because AgileRL fills a
departed AV's observation with NaN and IPPO samples from it (``probability tensor contains either
inf, nan``), and :class:`~ttc_sumo.envs.flat_infos.FlatInfos`, whose ``admissible`` key keeps the
shield's mask out of AgileRL's ``action_mask`` path, which fails on numpy masks (AgileRL 2.58's
``None in group_masks``: "The truth value of an array ... is ambiguous").
"""

from __future__ import annotations

import pytest

pytest.importorskip("agilerl")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from agilerl.algorithms import IPPO  # noqa: E402
from agilerl.utils.utils import make_multi_agent_vect_envs  # noqa: E402

from tests.clients.probes import Counting  # noqa: E402
from ttc_sumo.envs.fixed_agents import FixedAgentSet  # noqa: E402
from ttc_sumo.envs.flat_infos import FlatInfos  # noqa: E402
from ttc_sumo.envs.ramp_merge import RampMergeEnv  # noqa: E402

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

NUM_ENVS = 2
STEPS = 300  # env steps in all, 150 per env


def make() -> Counting:
    return Counting(FlatInfos(FixedAgentSet(RampMergeEnv("simple", obs="ttc_goal", safety="shield"))))


def test_ippo_collects_and_learns_on_the_vector_env():
    torch.set_num_threads(1)
    env = make_multi_agent_vect_envs(make, num_envs=NUM_ENVS)
    try:
        obs, info = env.reset(seed=0)
        agent_ids = list(env.agents)
        agent = IPPO(
            observation_spaces=[env.single_observation_space(a) for a in agent_ids],
            action_spaces=[env.single_action_space(a) for a in agent_ids],
            agent_ids=agent_ids,
            batch_size=64,
            learn_step=STEPS,
            update_epochs=2,
            net_config={"encoder_config": {"hidden_size": [64]}, "head_config": {"hidden_size": [64]}},
        )
        before = [p.detach().clone() for p in agent.actors["av"].parameters()]
        keys = ("states", "actions", "log_probs", "rewards", "dones", "values")
        rollout: dict[str, dict[str, list]] = {k: {a: [] for a in agent_ids} for k in keys}
        done = {a: np.zeros(NUM_ENVS) for a in agent_ids}
        episodes = 0
        for _ in range(agent.learn_step // NUM_ENVS):
            action, log_prob, _, value = agent.get_action(obs=obs, infos=info)
            next_obs, reward, term, trunc, info = env.step(action)
            for key, field in zip(keys, (obs, action, log_prob, reward, done, value), strict=True):
                for a in agent_ids:
                    rollout[key][a].append(field[a])
            done = {a: np.logical_or(term[a], trunc[a]).astype(np.float32) for a in agent_ids}
            ended = np.stack([done[a] for a in agent_ids]).astype(bool)
            assert (ended.all(axis=0) == ended.any(axis=0)).all()  # FixedAgentSet: every AV done together
            episodes += int(ended.all(axis=0).sum())
            obs = next_obs
        losses = agent.learn((*rollout.values(), next_obs, done))
        worker_steps, worker_resets = env.get_attr("steps"), env.get_attr("resets")
    finally:
        env.close()

    assert agent.shared_agent_ids == ["av"]  # av_0 .. av_3: one group, one shared actor and critic
    assert sum(worker_steps) == STEPS and len(rollout["states"]["av_0"]) == STEPS // NUM_ENVS
    states = np.stack([np.stack(rollout["states"][a]) for a in agent_ids])
    assert states.shape == (4, STEPS // NUM_ENVS, NUM_ENVS, 97) and np.isfinite(states).all()
    assert (states == 0).all(axis=-1).any()  # departed AVs: FixedAgentSet's zero observations
    assert episodes >= NUM_ENVS  # whole episodes (<= 80 decisions each) in both envs
    assert sum(worker_resets) == NUM_ENVS + episodes  # the workers reset after every episode
    assert set(losses) == {"av"} and np.isfinite(losses["av"])
    after = list(agent.actors["av"].parameters())
    assert all(torch.isfinite(p).all() for p in after)
    assert any(not torch.equal(b, p) for b, p in zip(before, after, strict=True))  # the learn step changed the actor
