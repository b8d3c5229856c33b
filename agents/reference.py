"""Policies: the :class:`Policy` protocol, the reference policies ``idle``, ``random`` and
``sumo`` (SUMO's own driver models), trace playback, and :func:`make_policy` (CLI names).

A policy maps the observations of the AVs still driving to their actions. Policies
that let SUMO drive the AVs say so with ``av_driver = "sumo"``; the environment must
then be built with the same ``av_driver``. The trained PPO policy is
:class:`agents.ppo.PPOPolicy` (``ppo:PATH``).
"""

from __future__ import annotations

from typing import Literal, Protocol

import numpy as np

from ttc_sumo.envs.trace import Trace
from ttc_sumo.state.actions import N_ACTIONS, Action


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


class TracePolicy:
    """Plays back the proposed actions of a recorded trace (:mod:`ttc_sumo.envs.trace`)."""

    name = "trace"

    def __init__(self, trace: Trace) -> None:
        self.trace = trace
        self.av_driver: Literal["policy", "sumo"] = trace.config.av_driver
        self._k = 0

    def reset(self, seed: int | None) -> None:
        self._k = 0

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        if self._k >= len(self.trace.decisions):
            raise ValueError(f"the trace has only {len(self.trace.decisions)} decisions but the episode goes on")
        actions = self.trace.decisions[self._k]["proposed"]
        self._k += 1
        return dict(actions)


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
