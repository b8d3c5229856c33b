"""BenchMARL's MAPPO on our env through a task class (docs/clients.md#benchmarl): one tiny
iteration with its default in-process evaluation env (the second env of the process: TraCI)."""

from __future__ import annotations

import pytest

pytest.importorskip("benchmarl")

from collections.abc import Callable  # noqa: E402

import torch  # noqa: E402
from benchmarl.environments.common import TaskClass  # noqa: E402
from torchrl.data import Composite  # noqa: E402
from torchrl.envs import EnvBase  # noqa: E402
from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402

from ttc_sumo.envs.flat_infos import FlatInfos  # noqa: E402
from ttc_sumo.envs.ramp_merge import RampMergeEnv  # noqa: E402

pytestmark = [pytest.mark.sumo, pytest.mark.slow]


class RampMergeTask(TaskClass):
    """Our env as a BenchMARL task; ``config``: ``RampMergeEnv`` keyword arguments."""

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device) -> Callable[[], EnvBase]:
        config = dict(self.config)
        scenario = config.pop("scenario", "simple")

        def make() -> EnvBase:
            env = FlatInfos(RampMergeEnv(scenario, **config))
            return PettingZooWrapper(
                env, use_mask=True, done_on_any=False, return_state=True, categorical_actions=True, seed=seed,
                device=device,
            )  # fmt: skip

        return make

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def has_state(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return 80  # decisions: the shipped scenarios' time_limit (s) at one decision per s

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.observation_spec["state"].clone()})

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.observation_spec.clone()
        for group in self.group_map(env):
            for key in list(spec[group].keys()):
                if key != "observation":
                    del spec[group][key]
        del spec["state"]
        return spec

    def info_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec

    @staticmethod
    def env_name() -> str:
        return "ttc_sumo"


def test_mappo_trains_one_iteration_and_evaluates_in_process(tmp_path):
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    torch.set_num_threads(1)
    config = ExperimentConfig.get_from_yaml()
    config.max_n_iters, config.max_n_frames = 1, None
    config.on_policy_collected_frames_per_batch = 120
    config.on_policy_n_envs_per_worker = 1
    config.on_policy_n_minibatch_iters = 1
    config.on_policy_minibatch_size = 60
    config.evaluation, config.evaluation_interval, config.evaluation_episodes = True, 120, 1
    config.render, config.loggers, config.create_json = False, ["csv"], False
    config.save_folder, config.checkpoint_at_end = str(tmp_path), False
    task = RampMergeTask("simple_shield", {"scenario": "simple", "obs": "ttc_goal", "safety": "shield"})
    model = MlpConfig(num_cells=[32], activation_class=torch.nn.Tanh, layer_class=torch.nn.Linear)
    experiment = Experiment(
        task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=model, critic_model_config=model,
        seed=0, config=config,
    )  # fmt: skip
    experiment.run()
    assert experiment.n_iters_performed == 1 and experiment.total_frames == 120
    logs = list(tmp_path.rglob("*.csv"))
    assert any("eval" in p.name for p in logs), [p.name for p in logs]  # the in-process evaluation ran
