"""What the client tests put around the env to watch it (not part of any recipe)."""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.wrappers import BaseParallelWrapper


class Counting(BaseParallelWrapper):
    """Counts steps and resets (in the process the env runs in)."""

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self.steps = self.resets = 0

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        self.resets += 1
        return self.env.reset(seed=seed, options=options)

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        self.steps += 1
        return self.env.step(actions)
