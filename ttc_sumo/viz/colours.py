"""The one colour policy of both views (``rgb_array`` frames and sumo-gui): AVs green, an AV whose
action the safety layer replaced orange, one it braked between decisions magenta, background
vehicles blue, static obstacles red."""

from __future__ import annotations

from ttc_sumo.viz.render import AV_GREEN, BRAKED_MAGENTA, ENV_BLUE, OBSTACLE_RED, SCS_ORANGE

RGB = tuple[int, int, int]


def av_colour(replaced: bool, braked: bool) -> RGB:
    """An AV's colour: replaced at the last decision, braked in the last period, or neither."""
    return SCS_ORANGE if replaced else BRAKED_MAGENTA if braked else AV_GREEN


def vehicle_colour(is_av: bool, is_static: bool, replaced: bool, braked: bool) -> RGB:
    """Any vehicle's colour (only AVs are ever replaced or braked)."""
    if replaced or braked or is_av:
        return av_colour(replaced, braked)
    return OBSTACLE_RED if is_static else ENV_BLUE
