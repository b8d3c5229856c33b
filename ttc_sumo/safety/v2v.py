"""The AVs' V2V channel: which broadcast plans each AV received at a decision.

Both the paper's SCS and the fail-safe shield resolve the AVs in turn against the plans the
others broadcast (their proposed actions, and the final ones of AVs resolved before). A scenario's
``v2v`` (:class:`~ttc_sumo.road.scenario.V2V`) makes that channel lossy and late:

* **loss**: each message from one AV to another is lost with probability ``loss``, drawn once per
  decision and ordered pair (the same pair loses or keeps both the proposed and the final plan),
  from a generator seeded by the episode's SUMO seed: the same episode loses the same messages;
* **delay** ``d``: a message arrives ``d`` decisions late, so a receiver never has a sender's
  current plan, only the action it executed ``d`` decisions ago (``stale``).

What a layer makes of a missing plan is the layer's: the SCS (as the paper's algorithm would)
treats a sender it did not hear as a vehicle without a plan, and a late one as executing its old
action now; the shield assumes the worst the sender's dynamics allow.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ttc_sumo.road.scenario import V2V


@dataclass(frozen=True)
class Broadcasts:
    """What each AV received at one decision (rows are snapshot rows).

    Attributes:
        heard: ``(n, n)`` bool; ``heard[i, j]``: AV ``i`` received AV ``j``'s message: on time,
            its plans of this decision; late (``delay > 0``), the one sent ``delay`` decisions ago.
        stale: row -> the action AV ``j`` executed ``delay`` decisions ago, what its late message
            carries (absent before it had one).
        delay: decisions a message takes (0: on time).
    """

    heard: np.ndarray
    stale: dict[int, int] = field(default_factory=dict)
    delay: int = 0


class V2VChannel:
    """The channel of one env: its loss draws and what each AV executed (for late messages)."""

    def __init__(self, spec: V2V, layer_models_faults: bool = True, layer: str = "") -> None:
        if not (layer_models_faults or (spec.loss == 0.0 and spec.delay == 0)):
            raise ValueError(f"safety layer {layer!r} does not model a faulty V2V channel (scenario v2v: {spec})")
        self.spec = spec
        self._rng = np.random.default_rng(0)
        self._history: deque[dict[str, int]] = deque(maxlen=max(spec.delay, 1))

    @property
    def perfect(self) -> bool:
        return self.spec.loss == 0.0 and self.spec.delay == 0

    def start(self, seed: int) -> None:
        """A new episode (``seed``: its SUMO seed)."""
        self._rng = np.random.default_rng([seed, 0x5632])  # its own stream: the start draws stay as they are
        self._history.clear()

    def broadcasts(self, ids: tuple[str, ...], avs: list[int]) -> Broadcasts:
        """This decision's receptions among the AVs at snapshot rows ``avs`` of a snapshot with ``ids``."""
        n = len(ids)
        heard = np.zeros((n, n), dtype=bool)
        rows = np.asarray(avs, dtype=np.int64)
        heard[np.ix_(rows, rows)] = self._rng.random((rows.size, rows.size)) >= self.spec.loss
        heard[np.arange(n), np.arange(n)] = True
        stale = {}
        if self.spec.delay > 0 and len(self._history) == self._history.maxlen:
            old = self._history[0]
            stale = {k: old[ids[k]] for k in avs if ids[k] in old}
        return Broadcasts(heard, stale, self.spec.delay)

    def record(self, executed: dict[str, int]) -> None:
        """The actions the AVs executed at this decision (what later messages will carry)."""
        self._history.append(dict(executed))
