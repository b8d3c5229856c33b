"""Policies: the :class:`Policy` protocol, the reference policies ``idle``, ``random`` and
``sumo`` (SUMO's own driver models), trace playback, and :func:`make_policy` (CLI names, from
the :data:`POLICIES` registry).

A policy maps the observations of the AVs still driving to their actions. Policies
that let SUMO drive the AVs say so with ``av_driver = "sumo"``; the environment must
then be built with the same ``av_driver``. The trained PPO policy is
:class:`agents.ppo.PPOPolicy` (``ppo:PATH``).

A new policy is one :class:`PolicyEntry` registered in :data:`POLICIES`, in your own module
(``POLICIES.register("mine", PolicyEntry("mine", "...", MyPolicy))``); ``make_policy``, the
CLI's ``--policy`` and its help then know it (see :mod:`ttc_sumo.registry` for plugins).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from ttc_sumo.envs.trace import Trace
from ttc_sumo.registry import Registry, UnknownName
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


@dataclass(frozen=True)
class PolicyEntry:
    """A policy by name (``--policy NAME`` or, with ``arg``, ``--policy NAME:ARG``).

    Attributes:
        name: the name (no ``:``).
        description: one line for listings.
        build: makes the policy: ``build()``, or ``build(ARG)`` for a policy that takes an argument.
        arg: the argument's placeholder in usage texts (``PATH`` of ``ppo:PATH``); None if it takes none.
    """

    name: str
    description: str
    build: Callable[..., Policy]
    arg: str | None = None

    def __post_init__(self) -> None:
        if ":" in self.name:
            raise ValueError(f"a policy name cannot contain ':' (it separates the argument): {self.name!r}")

    @property
    def usage(self) -> str:
        """``name`` or ``name:ARG``."""
        return f"{self.name}:{self.arg}" if self.arg is not None else self.name


def _ppo_policy(path: str) -> Policy:
    from agents.ppo import PPOPolicy  # torch and SB3 only when a ppo policy is made

    try:
        return PPOPolicy(path)
    except FileNotFoundError as exc:
        raise ValueError(f"policy 'ppo:{path}': {exc}") from None


#: The policies :func:`make_policy` knows, in the order usage texts list them.
POLICIES: Registry[PolicyEntry] = Registry("policy")
for _entry in (
    PolicyEntry("idle", "every AV keeps its lane and target speed", IdlePolicy),
    PolicyEntry("random", "uniformly random actions (seeded)", RandomPolicy),
    PolicyEntry("sumo", "SUMO's own driver models drive the AVs (the rule-based baseline)", SumoPolicy),
    PolicyEntry("ppo", "a trained model: its zip, its run directory or a shipped controller", _ppo_policy, "PATH"),
):
    POLICIES.register(_entry.name, _entry)


def policy_usage(sep: str = " | ") -> str:
    """The policy specs :func:`make_policy` takes, e.g. ``idle | random | sumo | ppo:PATH``."""
    return sep.join(entry.usage for _, entry in POLICIES.items())


def make_policy(spec: str) -> Policy:
    """A policy from its spec, ``NAME`` or ``NAME:ARG`` (see :data:`POLICIES`): ``idle``,
    ``random``, ``sumo`` or ``ppo:PATH`` (a model zip or a training output directory)."""
    name, colon, arg = spec.partition(":")
    try:
        entry = POLICIES.get(name)
    except UnknownName:
        entry = None
    if entry is None or bool(colon) != (entry.arg is not None):
        *others, last = [e.usage for _, e in POLICIES.items()]
        choices = f"{', '.join(others)} or {last}" if others else last
        raise UnknownName(f"unknown policy '{spec}'; choose one of {choices}")
    return entry.build(arg) if entry.arg is not None else entry.build()
