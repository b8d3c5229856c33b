"""The env's ``rgb_array`` view: a top-down frame of the last decision that follows the AVs."""

from __future__ import annotations

from collections.abc import Callable, Collection
from pathlib import Path

import numpy as np

from ttc_sumo.state.readings import VehicleParams, VehicleReadings
from ttc_sumo.viz.colours import vehicle_colour
from ttc_sumo.viz.render import LEGEND_PX, TopDownRenderer, annotate


class RgbView:
    """Frames ``(H, W, 3)`` uint8 of ``size`` pixels, ``span`` metres wide, the road framed below a
    legend band (see :meth:`ttc_sumo.envs.ramp_merge.RampMergeEnv.render`)."""

    def __init__(self, net: Path, size: tuple[int, int], span: float) -> None:
        self.size = size
        self.span = span
        self._renderer = TopDownRenderer(net, *size)

    def frame(
        self,
        readings: VehicleReadings,
        params_of: Callable[[str], VehicleParams],
        agents: Collection[str],
        marks: tuple[Collection[str], Collection[str]],
        title: str,
        time_s: float,
        road_end: float,
    ) -> np.ndarray:
        """The frame of ``readings``, centred on the driving ``agents`` (``marks``: the AVs
        replaced at the last decision and those braked in the last period)."""
        replaced, braked = marks
        ids = readings.ids
        xy = readings.xy if readings.xy is not None else np.zeros((0, 2))
        heading = readings.heading if readings.heading is not None else np.zeros(0)
        avs = [readings.index[a] for a in agents if a in readings.index] or list(range(len(ids)))
        center = float(np.mean(xy[avs, 0])) if len(ids) else road_end / 2
        self._renderer.follow(center, self.span, self._framed_y_range(center))
        colors = np.empty((len(ids), 3), dtype=np.uint8)
        length = np.empty(len(ids))
        labels = []
        for i, vid in enumerate(ids):
            p = params_of(vid)
            length[i] = p.length
            colors[i] = vehicle_colour(p.is_av, p.is_static, vid in replaced, vid in braked)
            if p.is_av:
                labels.append(((float(xy[i, 0]), float(xy[i, 1])), f"{readings.speed[i]:.0f}"))
        image = self._renderer.render(xy, heading, length, 1.8, colors)
        return annotate(image, self._renderer, title=title, time_s=time_s, labels=labels)

    def _framed_y_range(self, center: float) -> tuple[float, float]:
        """The y range (m) that shows the lanes around ``center`` below the legend band: at
        the frame's width scale if they fit, else all of them (the view then widens)."""
        w, h = self.size
        scale = w / self.span  # px per metre if the width sets the scale
        lo, hi = self._renderer.lanes_y_range(center - self.span / 2, center + self.span / 2)
        lo, hi = round(lo / 4) * 4 - 4.0, round(hi / 4) * 4 + 4.0  # 4 m steps: fewer redraws
        top = hi + (LEGEND_PX + 14) / scale  # room for the legend and the speed labels
        spare = max(0.0, h / scale - (top - lo))  # centre the road in what is left
        return (lo - spare / 2, top + spare / 2)
