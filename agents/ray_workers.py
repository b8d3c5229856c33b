"""The SUMO workers of one training run as Ray actors (``train --worker-backend ray``).

:class:`RayEnvPool` has the interface of :class:`agents.workers.EnvPool`: ``n_workers``
actors, each a process of its own with one :class:`~ttc_sumo.envs.ramp_merge.RampMergeEnv` (libsumo: one
simulation per process), so that one run can collect from the cores of several machines. The
actors get the same env arguments and seeds as the worker processes would, so the rollouts
are the same (tested). Without a running Ray (``RAY_ADDRESS`` or ``ray.init`` before) a local
instance sized to the machine is started and stopped with the pool.
"""

from __future__ import annotations

import os
from typing import Any

from agents.workers import StepResult, WorkerError, scenario_agents


class _EnvActor:
    """One env in one Ray actor process."""

    def __init__(self, env_kwargs: dict[str, Any]) -> None:
        import torch

        torch.set_num_threads(1)
        from ttc_sumo.envs.ramp_merge import RampMergeEnv

        self.env = RampMergeEnv(**env_kwargs)

    def reset(self, seed: int) -> tuple[dict, dict]:
        return self.env.reset(seed=seed)

    def step(self, actions: dict[str, int]) -> StepResult:
        return self.env.step(actions)

    def close(self) -> None:
        self.env.close()


class RayEnvPool:
    """``n_workers`` envs as Ray actors, stepped together (see the module docstring)."""

    def __init__(self, env_kwargs: dict[str, Any], n_workers: int, cpus_per_worker: float = 1.0) -> None:
        if n_workers < 1:
            raise ValueError(f"the Ray worker backend needs n_workers >= 1, got {n_workers}")
        from agents.ray_cluster import start_ray

        # the cluster in RAY_ADDRESS if set, else a local instance sized to the machine
        ray, self._started = start_ray(os.environ.get("RAY_ADDRESS"))
        self._ray = ray
        self.env_kwargs = env_kwargs
        self.in_process = False
        self.size = n_workers
        actor = ray.remote(num_cpus=cpus_per_worker)(_EnvActor)
        self._actors = [actor.remote(env_kwargs) for _ in range(n_workers)]
        self._get([a.__ray_ready__.remote() for a in self._actors])

    @property
    def possible_agents(self) -> list[str]:
        return scenario_agents(self.env_kwargs)

    def _get(self, refs: list) -> list:
        try:
            return self._ray.get(refs)
        except self._ray.exceptions.RayError as exc:
            raise WorkerError(f"a Ray environment worker failed: {exc}") from None

    def reset(self, seeds: dict[int, int]) -> dict[int, tuple[dict, dict]]:
        keys = list(seeds)
        return dict(zip(keys, self._get([self._actors[i].reset.remote(seeds[i]) for i in keys]), strict=True))

    def step(self, actions: dict[int, dict[str, int]]) -> dict[int, StepResult]:
        keys = list(actions)
        return dict(zip(keys, self._get([self._actors[i].step.remote(actions[i]) for i in keys]), strict=True))

    def close(self) -> None:
        ray = self._ray
        for a in self._actors:
            try:
                ray.get(a.close.remote(), timeout=30)
            except Exception:  # a dead actor has nothing left to close
                pass
            ray.kill(a)
        self._actors = []
        if self._started and ray.is_initialized():
            ray.shutdown()
            self._started = False

    def __enter__(self) -> RayEnvPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
