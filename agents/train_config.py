"""What defines a training run: :class:`TrainConfig` (Table 1 defaults) and :data:`DEFAULT_TRAIN_ENV`.

Without torch or SB3 (they come with :mod:`agents.train`, which re-exports both): the CLI builds
the flags of ``ttc-sumo train`` from these fields, their defaults, types and descriptions. A
field's flag is ``--`` + its name with ``_`` as ``-``, unless the field says otherwise
(``json_schema_extra={"flag": "--workers"}``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveInt, model_validator

from agents.seeds import SeedScheme, policy_seed
from ttc_sumo.config_errors import FieldsError
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.envs.migrations import migrate_env_options
from ttc_sumo.road.scenario import RewardWeights, Scenario, load_scenario

if TYPE_CHECKING:
    from agents.ppo import SharedPPO
    from agents.rollout import SharedPolicyCollector

#: The env options of a training run unless given: the paper's proposed method.
DEFAULT_TRAIN_ENV = EnvConfig(obs="ttc", safety="scs")
#: Env options that training configs written before :class:`EnvConfig` kept at the top level.
_LEGACY_ENV_KEYS = ("obs", "scs", "ttc_threshold", "scs_brake")


#: Run seeds stay below this, so no run ever trains or evaluates on the held-out suite
#: (:mod:`agents.heldout`).
MAX_RUN_SEED = 100_000_000


class TrainConfig(BaseModel):
    """Everything that defines a training run (Table 1 defaults).

    ``env`` is the :class:`~ttc_sumo.envs.config.EnvConfig` of the training episodes (and of
    the evaluations). The flat ``obs`` / ``scs`` / ``ttc_threshold`` / ``scs_brake`` keys of
    older ``config.json`` files (and as keywords) are accepted and moved into ``env``.
    Each field's ``description`` is its one-line documentation (and the help of its CLI flag).
    """

    model_config = ConfigDict(extra="forbid")

    scenario: str = Field("simple", description="simple | hard | single | path/to/scenario.yaml")
    env: EnvConfig = Field(DEFAULT_TRAIN_ENV, description="the env options of the training episodes and evaluations")
    timesteps: PositiveInt = Field(300_000, description="AV transitions to train on, rounded up to whole updates")
    seed: int = Field(
        0,
        ge=0,
        lt=MAX_RUN_SEED,
        description="seed of the initial weights and of the training episodes (below 100,000,000: "
        "the held-out evaluation suite's episodes are seeded apart from every run's)",
    )
    seed_scheme: SeedScheme = Field(
        "streams",
        description="streams: independent episode streams per run and purpose, the final evaluation on the "
        "held-out suite; offset: seed + k (runs made before it; read from their saved configs)",
    )
    n_steps: PositiveInt = Field(240, description="Table 1 buffer size (per 'environment')")
    n_envs: PositiveInt = Field(
        32, description="Table 1 parallel environments: AV transitions per update = n_steps * n_envs"
    )
    batch_size: PositiveInt = Field(64, description="minibatch size of the PPO updates, in AV transitions")
    learning_rate: float = Field(5e-4, gt=0, description="Adam learning rate")
    clip_range: float = Field(0.2, gt=0, description="PPO clip range")
    n_epochs: PositiveInt = Field(10, description="passes over each update's transitions")
    gamma: float = Field(0.99, gt=0, le=1, description="discount factor")
    gae_lambda: float = Field(0.95, gt=0, le=1, description="GAE lambda")
    ent_coef: float = Field(0.01, ge=0, description="entropy bonus coefficient")
    net_arch: list[PositiveInt] = Field([256, 256], description="hidden layer sizes of the actor and the critic")
    learn_from: Literal["executed", "proposed"] = Field(
        "executed", description="the action stored where a safety layer replaced one: the executed or the proposed"
    )
    n_workers: int = Field(
        0,
        ge=0,
        description="SUMO worker processes; 0 = in this process (fastest on 2 cores)",
        json_schema_extra={"flag": "--workers"},
    )
    worker_backend: Literal["process", "ray"] = Field(
        "process",
        description="process: the SUMO workers as local processes; ray: as Ray actors (agents.ray_workers; a "
        "running cluster via RAY_ADDRESS, else local)",
    )
    eval_every: PositiveInt = Field(15_360, description="timesteps between evaluations")
    eval_episodes: PositiveInt = Field(5, description="episodes per evaluation point")
    checkpoint_every: PositiveInt = Field(4, description="updates between checkpoints")
    reward: RewardWeights | None = Field(
        None, description="reward weights of the training episodes instead of the scenario's (None: the scenario's)"
    )

    @model_validator(mode="before")
    @classmethod
    def _legacy_env_keys(cls, data: Any) -> Any:
        if not isinstance(data, dict) or not any(k in data for k in _LEGACY_ENV_KEYS):
            return data
        if "env" in data:
            raise ValueError(f"give the env options either in env or as {', '.join(_LEGACY_ENV_KEYS)}, not both")
        data = dict(data)
        legacy = {k: data.pop(k) for k in _LEGACY_ENV_KEYS if k in data}
        data["env"] = migrate_env_options({"obs": DEFAULT_TRAIN_ENV.obs, "scs": DEFAULT_TRAIN_ENV.scs, **legacy})
        return data

    @model_validator(mode="after")
    def _ray_needs_workers(self) -> TrainConfig:
        if self.worker_backend == "ray" and self.n_workers < 1:
            raise FieldsError("{worker_backend} 'ray' places the SUMO workers on Ray: give {n_workers} >= 1")
        return self

    @model_validator(mode="after")
    def _batch_fits_an_update(self) -> TrainConfig:
        if self.batch_size > self.n_steps * self.n_envs:
            raise FieldsError(
                "{batch_size} {batch} is larger than one update ({n_steps} x {n_envs} = {steps} x {envs} = "
                "{total} transitions)",
                batch=self.batch_size,
                steps=self.n_steps,
                envs=self.n_envs,
                total=self.n_steps * self.n_envs,
            )
        return self

    @property
    def obs(self) -> str:
        return self.env.obs

    @property
    def scs(self) -> bool:
        return self.env.scs

    @property
    def scs_brake(self) -> bool:
        return self.env.scs_brake

    @property
    def ttc_threshold(self) -> float:
        return self.env.ttc_threshold

    @property
    def transitions_per_update(self) -> int:
        return self.n_steps * self.n_envs

    def build_model(
        self, tensorboard_log: str | None = None, collector: SharedPolicyCollector | None = None
    ) -> SharedPPO:
        """A fresh :class:`SharedPPO` with this config's spaces and hyper-parameters
        (``collector``: where its rollouts come from; needed before ``learn()``)."""
        from gymnasium import spaces

        from agents.masked_policy import carries_mask
        from agents.ppo import build_model  # torch and SB3 only when a model is built
        from ttc_sumo.state.actions import N_ACTIONS

        return build_model(
            self.env.observation_space(),
            spaces.Discrete(N_ACTIONS),
            transitions_per_update=self.transitions_per_update,
            batch_size=self.batch_size,
            learning_rate=self.learning_rate,
            clip_range=self.clip_range,
            n_epochs=self.n_epochs,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            ent_coef=self.ent_coef,
            net_arch=self.net_arch,
            seed=policy_seed(self.seed, self.seed_scheme),
            tensorboard_log=tensorboard_log,
            collector=collector,
            masked=carries_mask(self.env.obs),
        )

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~ttc_sumo.envs.ramp_merge.RampMergeEnv` for the training episodes."""
        return {"scenario": self.training_scenario(), "config": self.env}

    def training_scenario(self) -> Scenario:
        """The scenario of the training episodes: :attr:`scenario` with :attr:`reward` if given."""
        sc = load_scenario(self.scenario)
        return sc if self.reward is None else sc.model_copy(update={"reward": self.reward})


def saved_train_config(data: dict[str, Any]) -> TrainConfig:
    """A run's ``config.json`` ``"train"`` entry as a :class:`TrainConfig`: one written before the
    seed schemes (no ``seed_scheme``) ran with ``offset``, so it keeps it."""
    return TrainConfig.model_validate({"seed_scheme": "offset", **data})
