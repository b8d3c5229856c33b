"""Where every random number of a run comes from: one run seed, independent streams per purpose.

Scheme ``streams`` (new runs): episode ``k`` of a purpose's stream is seeded
``episode_seed(run_seed, purpose, k)``, a number below the held-out suite's first seed drawn from
``numpy.random.SeedSequence([run_seed, purpose, k])``; the policy's initial weights and its action
sampling (SB3's and torch's generators) take ``policy_seed(run_seed)``. Streams of different runs
and purposes are independent (a shared episode between two runs happens only by chance, about
once in 10^9 pairs), each is reproducible from the run seed and resumable (``k`` is the count of
episodes started), and none reaches the held-out suite (:mod:`agents.heldout`).

Scheme ``offset`` (runs made before it, read from their saved configs): training episode ``k`` is
``run_seed + k``, periodic evaluation ``run_seed + 10,000,000 + k``, final evaluation
``run_seed + 20,000,000 + k``, and the policy takes ``run_seed``: so run ``s + 1`` trained on run
``s``'s episodes shifted by one, and every run's final evaluation shared its episodes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np

SeedScheme = Literal["offset", "streams"]
Purpose = Literal["train", "eval", "final"]

#: Stream numbers of the purposes (part of the scheme: never renumber).
PURPOSES: dict[str, int] = {"train": 0, "eval": 1, "final": 2, "policy": 3}
#: ``offset``'s starts per purpose.
OFFSETS: dict[str, int] = {"train": 0, "eval": 10_000_000, "final": 20_000_000}
#: The held-out evaluation suite's first seed (:mod:`agents.heldout`); every stream stays below it.
HELDOUT_SEED = 1_000_000_000
SEED_LIMIT = HELDOUT_SEED


def episode_seed(run_seed: int, purpose: Purpose, k: int, scheme: SeedScheme = "streams") -> int:
    """The seed of episode ``k`` of ``purpose`` in run ``run_seed``."""
    if scheme == "offset":
        return run_seed + OFFSETS[purpose] + k
    state = np.random.SeedSequence([run_seed, PURPOSES[purpose], k]).generate_state(2, np.uint32)
    return int((int(state[0]) << 32 | int(state[1])) % SEED_LIMIT)


def episode_seeds(run_seed: int, purpose: Purpose, scheme: SeedScheme = "streams") -> Callable[[int], int]:
    """``k -> episode_seed(run_seed, purpose, k, scheme)``."""
    return lambda k: episode_seed(run_seed, purpose, k, scheme)


def seed_function(seed: int | Callable[[int], int]) -> Callable[[int], int]:
    """A stream as ``k -> seed``: a function as it is, an int ``seed`` as ``seed + k`` (the offset form)."""
    return seed if callable(seed) else (lambda k: seed + k)


def policy_seed(run_seed: int, scheme: SeedScheme = "streams") -> int:
    """The seed of the policy's initial weights and action sampling."""
    if scheme == "offset":
        return run_seed
    return int(np.random.SeedSequence([run_seed, PURPOSES["policy"]]).generate_state(1, np.uint32)[0] >> 1)
