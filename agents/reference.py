"""Reference policies: ``idle``, ``random`` and ``sumo`` (SUMO's own driver models).

A policy maps the observations of the AVs still driving to their actions. Policies
that let SUMO drive the AVs say so with ``av_driver = "sumo"``; the environment must
then be built with the same ``av_driver``.
"""

from __future__ import annotations

from typing import Literal, Protocol

import numpy as np

from ttc_sumo.actions import N_ACTIONS, Action


class Policy(Protocol):
    """What the runner, the CLI and the safety layer need of a policy."""

    name: str
    av_driver: Literal["policy", "sumo"]

    def reset(self, seed: int | None) -> None:
        """Start an episode; a seeded policy is reproducible."""

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        """Actions of the AVs in ``observations``."""


class IdlePolicy:
    """Every AV keeps its lane and target speed (ramp AVs hit the barrier)."""

    name = "idle"
    av_driver: Literal["policy", "sumo"] = "policy"

    def reset(self, seed: int | None) -> None:
        return None

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        return dict.fromkeys(observations, int(Action.IDLE))


class RandomPolicy:
    """Uniformly random actions from its own seeded generator."""

    name = "random"
    av_driver: Literal["policy", "sumo"] = "policy"

    def __init__(self) -> None:
        self._rng = np.random.default_rng()

    def reset(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        agents = sorted(observations)
        picks = self._rng.integers(0, N_ACTIONS, size=len(agents))
        return {a: int(p) for a, p in zip(agents, picks, strict=True)}


class SumoPolicy:
    """The rule-based baseline: SUMO's Krauss + LC2013 drive the AVs, safety on,
    routed to the off-ramp. Actions are ignored."""

    name = "sumo"
    av_driver: Literal["policy", "sumo"] = "sumo"

    def reset(self, seed: int | None) -> None:
        return None

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        return {}


REFERENCE_POLICIES = {"idle": IdlePolicy, "random": RandomPolicy, "sumo": SumoPolicy}


def make_policy(spec: str) -> Policy:
    """A policy from its CLI name: ``idle``, ``random``, ``sumo`` or ``ppo:PATH`` (a model
    zip or a training output directory)."""
    if spec in REFERENCE_POLICIES:
        return REFERENCE_POLICIES[spec]()
    if spec.startswith("ppo:"):
        from agents.ppo import PPOPolicy

        try:
            return PPOPolicy(spec[4:])
        except FileNotFoundError as exc:
            raise ValueError(f"policy '{spec}': {exc}") from None
    raise ValueError(f"unknown policy '{spec}'; choose one of {', '.join(REFERENCE_POLICIES)} or ppo:PATH")
