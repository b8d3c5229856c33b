"""``--safety sumo``: SUMO's own safety for the AVs, the rule-based layer to beat.

Not a layer object: the env hands every AV to SUMO with its safety on (speed mode 31: the
safe speed of its car-following model within its accel/decel limits; lane-change mode 512:
no changes of its own, and a requested change only where the new follower keeps its secure
gap, asked for during the whole decision period). The policy still chooses the actions; SUMO
executes them only as far as they are safe, so a lane change that did not happen is not
counted as one (see :class:`ttc_sumo.envs.ramp_merge.RampMergeEnv`).
"""

from __future__ import annotations

from ttc_sumo.safety.base import SAFETY_LAYERS, SafetyLayerType

SAFETY_LAYERS.register(
    "sumo",
    SafetyLayerType(
        "SUMO's own safety for the AVs (safe speed, lane changes only into safe gaps)",
        build=lambda ctx: None,
        label=lambda s: "sumo-safety",
        sumo_guarded=True,
    ),
)
