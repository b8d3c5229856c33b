"""skrl's MAPPO on the ParallelEnv (docs/clients.md#skrl): a few hundred steps on the real SUMO.

skrl's PettingZoo wrapper reads ``observation_spaces`` / ``state_space`` from ``env.unwrapped`` and
calls ``state()`` every step; its multi-agent trainer reads every possible agent's observation at
every step, so the AVs stay in the dicts through :class:`~ttc_sumo.envs.fixed_agents.FixedAgentSet`.
"""

from __future__ import annotations

import logging
from typing import Any

import pytest

skrl = pytest.importorskip("skrl")

import torch  # noqa: E402
from skrl.envs.wrappers.torch import wrap_env  # noqa: E402
from skrl.memories.torch import RandomMemory  # noqa: E402
from skrl.models.torch import CategoricalMixin, DeterministicMixin, Model  # noqa: E402
from skrl.multi_agents.torch.mappo import MAPPO, MAPPO_CFG  # noqa: E402
from skrl.trainers.torch import SequentialTrainer  # noqa: E402

from tests.clients.probes import Counting  # noqa: E402
from ttc_sumo.envs.fixed_agents import FixedAgentSet  # noqa: E402
from ttc_sumo.envs.ramp_merge import RampMergeEnv  # noqa: E402

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

STEPS = 300
ROLLOUTS = 64


class Policy(CategoricalMixin, Model):
    """A per-AV categorical policy on the AV's observation."""

    def __init__(self, observation_space: Any, action_space: Any, device: Any) -> None:
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        CategoricalMixin.__init__(self)
        self.net = torch.nn.Sequential(
            torch.nn.Linear(self.num_observations, 64), torch.nn.Tanh(), torch.nn.Linear(64, self.num_actions)
        )

    def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict]:
        return self.net(inputs["observations"]), {}


class CentralValue(DeterministicMixin, Model):
    """MAPPO's centralised critic on the env's global ``state()``."""

    def __init__(self, state_space: Any, action_space: Any, device: Any) -> None:
        Model.__init__(self, state_space=state_space, action_space=action_space, device=device)
        DeterministicMixin.__init__(self)
        self.net = torch.nn.Sequential(torch.nn.Linear(self.num_states, 64), torch.nn.Tanh(), torch.nn.Linear(64, 1))

    def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict]:
        return self.net(inputs["states"]), {}


def test_mappo_trains_on_the_parallel_env(tmp_path):
    torch.set_num_threads(1)
    # skrl's trainer logs "Closing environment" at exit, after pytest has closed the captured stream
    skrl.logger.setLevel(logging.WARNING)
    probe = Counting(FixedAgentSet(RampMergeEnv("simple", obs="ttc_goal", safety="shield")))
    env = wrap_env(probe, wrapper="pettingzoo")
    agents = env.possible_agents
    models = {
        a: {
            "policy": Policy(env.observation_space(a), env.action_space(a), env.device),
            "value": CentralValue(env.state_space(a), env.action_space(a), env.device),
        }
        for a in agents
    }
    memories = {a: RandomMemory(memory_size=ROLLOUTS, device=env.device) for a in agents}
    # skrl 2.1's config expansion rejects its own empty-dict defaults: give those fields per agent
    per_agent = {a: {} for a in agents}
    cfg = MAPPO_CFG(
        rollouts=ROLLOUTS,
        learning_epochs=2,
        mini_batches=2,
        learning_rate_scheduler_kwargs=per_agent,
        observation_preprocessor_kwargs=per_agent,
        state_preprocessor_kwargs=per_agent,
        value_preprocessor_kwargs=per_agent,
    )
    cfg.experiment.directory = str(tmp_path)
    agent = MAPPO(
        possible_agents=agents,
        models=models,
        memories=memories,
        observation_spaces=env.observation_spaces,
        state_spaces=env.state_spaces,
        action_spaces=env.action_spaces,
        device=env.device,
        cfg=cfg,
    )
    before = [p.detach().clone() for p in models[agents[0]]["policy"].parameters()]
    trainer = SequentialTrainer(env=env, agents=agent, cfg={"timesteps": STEPS, "headless": True})
    trainer.cfg.disable_progressbar = True
    trainer.train()
    state = env.state()[agents[0]]
    env.close()

    assert probe.steps == STEPS
    assert probe.resets >= 1 + STEPS // 60  # the trainer reset after every finished episode (< 60 decisions)
    after = list(models[agents[0]]["policy"].parameters())
    assert all(torch.isfinite(p).all() for p in after)
    assert any(not torch.equal(b, p) for b, p in zip(before, after, strict=True))  # the updates changed the policy
    assert state.shape == (1, env.state_space(agents[0]).shape[0])  # the env's global state, batched by skrl
