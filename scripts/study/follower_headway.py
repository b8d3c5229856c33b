"""A probe of where the shield's speed goes (issue 21), as a ``--plugin`` module: registers
``--safety shield-yield-tau0``, the yielding shield whose check of a SUMO-driven new follower
drops the ``tau`` (headway) term of SUMO's secure gap (``Shield(headway=0)``). The follower's own
one-step-late fail-safe toward the AV stays, so no AV can be hit; what it gives up is that the
follower may have to brake harder than its model plans to (up to its ``emergencyDecel``).

    PYTHONPATH=scripts/study ttc-sumo --plugin follower_headway heldout --scenario simple \\
        --policy ppo:results/controllers/simple_ttc_goal_yield_slow.zip --safety shield-yield-tau0 \\
        --episodes 100 --workers 1 --out results/study/follower_headway/simple \\
        --against results/heldout/simple_ttc_goal_yield_slow

A probe, not a method: it is not in the package's registry and nothing trains with it.
"""

from __future__ import annotations

from ttc_sumo.safety.base import SAFETY_LAYERS
from ttc_sumo.safety.shield import _shield_layer

NAME = "shield-yield-tau0"

if NAME not in SAFETY_LAYERS.names():
    SAFETY_LAYERS.register(
        NAME,
        _shield_layer(
            NAME,
            "probe: the yielding shield, a SUMO follower's secure gap without its tau term",
            replacement="yield",
            headway=0.0,
        ),
    )
