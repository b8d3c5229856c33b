"""The env's sumo-gui view: the camera follows an AV, and the AVs wear the colours of
:mod:`ttc_sumo.viz.colours` (does nothing without the GUI)."""

from __future__ import annotations

from collections.abc import Collection, Container

from ttc_sumo.sim.simulation import SumoSimulation
from ttc_sumo.viz.colours import av_colour

GUI_ZOOM = 450.0  # sumo-gui zoom (%): ~240 m around the tracked AV in a 1280-px view


class GuiView:
    """What sumo-gui shows of an episode."""

    def __init__(self, sim: SumoSimulation) -> None:
        self.sim = sim
        self.tracked: str | None = None

    @property
    def on(self) -> bool:
        return self.sim.gui

    def start(self, agents: list[str]) -> None:
        """A new episode: zoom in and follow its first AV."""
        self.tracked = None
        if self.on:
            self.sim.gui_zoom(GUI_ZOOM)
            self.follow(agents)

    def follow(self, agents: list[str]) -> None:
        """Keep the camera on an AV that is still driving, centred on it at every decision."""
        if not self.on or not agents:
            return
        if self.tracked not in agents:
            self.tracked = agents[0]
            self.sim.gui_track(self.tracked)
        # sumo-gui centres a tracked vehicle in its own thread, which at --delay 0 on a loaded
        # machine lagged the simulation by seconds (screenshots of an empty road; SUMO #18018):
        # the view's offset, set from the simulation's position, is what the next screenshot shows
        xy, _ = self.sim.read_xy([self.tracked])
        self.sim.gui_center((float(xy[0, 0]), float(xy[0, 1])))

    def show_decision(
        self, replaced: Collection[str], before: tuple[Collection[str], Collection[str]], live: Container[str]
    ) -> None:
        """Colours at a decision: orange if the layer replaced the action now, magenta if it braked
        the AV during the last period (``before``: last decision's replaced and braked AVs), else
        green again; only for the AVs still in SUMO (``live``)."""
        if not self.on:
            return
        for vid in set(replaced) | set(before[0]) | set(before[1]):
            if vid in live:
                self._paint(vid, av_colour(vid in replaced, vid in before[1]))

    def braked(self, vids: list[str]) -> None:
        """AVs the supervising layer started to brake."""
        if self.on:
            for vid in vids:
                self._paint(vid, av_colour(False, True))

    def _paint(self, vid: str, rgb: tuple[int, int, int]) -> None:
        r, g, b = rgb
        self.sim.set_color(vid, (int(r), int(g), int(b), 255))
