"""The one adapter that owns libsumo: starting, stepping and reading a SUMO simulation.

libsumo runs a single simulation per process and a second ``libsumo.start`` silently
replaces the first. Here a :class:`SumoSimulation` that starts while another one is live takes
SUMO over: the other is stopped and refuses to be driven (:meth:`SumoSimulation.check_live`
raises, naming the fix) until it is started again, which takes SUMO back. Nothing is driven on
the wrong simulation; two envs used in turn at episode boundaries (each ``reset`` reloads)
work, interleaving their steps does not. Use subprocess-based vector envs for parallelism.

Collision options (chosen for AV training; see docs/env.md, "Collision options"):

* ``--collision.mingap-factor 0``: only physical contact (gap < 0) is a collision, not a
  gap below ``minGap`` (SUMO's default).
* ``--collision.action warn``: SUMO reports the collision and we remove every vehicle
  involved ourselves (collider *and* victim), except static obstacles, which stay.
* ``--time-to-teleport -1``: vehicles never teleport away from a jam or a lane end.
* ``--insertion-checks none``: vehicles start exactly where the scenario put them (the
  spawn sampler guarantees they do not overlap).
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ttc_sumo.road.network import NetworkError, sumo_binary
from ttc_sumo.sim.errors import SimulationError  # raised here; defined without libsumo (the CLI catches it)

log = logging.getLogger(__name__)

# libsumo prints a warning to stdout on import when pyarrow (e.g. from ray[rllib]) has another
# version than the Arrow it was built with; it uses Arrow only to write Parquet outputs, which
# nothing here asks for. Keep stdout clean for our output (--version, tables) and log it.
with contextlib.redirect_stdout(io.StringIO()) as _said:
    import libsumo
if _said.getvalue().strip():
    log.debug("libsumo on import: %s", " ".join(_said.getvalue().split()))

# SUMO speed mode 6: keep the accel/decel limits, drop the safe-speed check (rear-end
# collisions become possible). Lane-change mode 0: no autonomous lane changes, and
# changeLane requests are executed immediately, safe or not.
SPEED_MODE_UNSAFE = 6
LANE_CHANGE_MODE_MANUAL = 0
SPEED_MODE_DEFAULT = 31
LANE_CHANGE_MODE_DEFAULT = 1621
# SUMO's safety for a TraCI-driven vehicle: safe speed, accel/decel limits, right of way
# (speed mode 31); no lane changes of its own, and requested ones only where the new
# follower keeps its secure gap (lane-change mode 512: bits 8-9 = 2).
SPEED_MODE_SAFE = 31
LANE_CHANGE_MODE_GUARDED = 512

_LANE, _POS, _SPEED = libsumo.constants.VAR_LANE_ID, libsumo.constants.VAR_LANEPOSITION, libsumo.constants.VAR_SPEED
_WATCHED_VARS = (_LANE, _POS, _SPEED)

_owner: SumoSimulation | None = None
# libsumo's own step without its Python step-listener dispatch (~1-2 us of a ~25 us step;
# nothing here registers listeners); the public one where a libsumo lacks it.
_sumo_step = getattr(libsumo, "_libsumo_step", libsumo.simulation.step)


class SumoSimulation:
    """A SUMO run driven through libsumo.

    Args:
        net: the ``.net.xml``.
        route_files: route files with vTypes and routes (vehicles are added at runtime).
        step_length: SUMO step (s).
        gui: run ``sumo-gui`` instead of ``sumo`` (needs a display, e.g. Xvfb).
        gui_delay: ms sumo-gui waits per step so that people can watch.
        extra_args: more SUMO options, e.g. ``["--fcd-output", "fcd.xml"]``.
    """

    def __init__(
        self,
        net: Path,
        route_files: Sequence[Path] = (),
        step_length: float = 0.1,
        gui: bool = False,
        gui_delay: float = 50.0,
        extra_args: Sequence[str] = (),
    ) -> None:
        self.net = Path(net)
        self.route_files = [Path(p) for p in route_files]
        self.step_length = float(step_length)
        self.gui = gui
        self.gui_delay = gui_delay
        self.gui_window = (1280, 480)
        self.extra_args = list(extra_args)
        self._running = False
        self._checked = False
        self._evicted = False
        self._watched: set[str] = set()

    # -- lifecycle -------------------------------------------------------------------

    def _args(self, seed: int, gui: bool | None = None) -> list[str]:
        args = [
            "--net-file",
            str(self.net),
            "--step-length",
            repr(self.step_length),
            "--seed",
            str(int(seed)),
            "--collision.action",
            "warn",
            "--collision.mingap-factor",
            "0",
            "--time-to-teleport",
            "-1",
            "--insertion-checks",
            "none",
            "--no-step-log",
            "true",
            "--no-warnings",
            "true",
            "--duration-log.disable",
            "true",
        ]
        if self.route_files:
            args += ["--route-files", ",".join(str(p) for p in self.route_files)]
        if self.gui if gui is None else gui:
            args += ["--start", "true", "--quit-on-end", "true", "--delay", repr(self.gui_delay)]
            args += ["--window-size", f"{self.gui_window[0]},{self.gui_window[1]}", "--window-pos", "0,0"]
        return args + self.extra_args

    def start(self, seed: int, extra_args: Sequence[str] = ()) -> None:
        """Start SUMO (or reload it, which is much cheaper) with ``seed`` and, for this run
        only, ``extra_args`` (e.g. per-episode output files)."""
        if _owner is not None and _owner is not self:
            _owner._taken_over()
        self._check_inputs()
        self._watched = set()  # a (re)load drops SUMO's subscriptions
        args = self._args(seed) + list(extra_args)
        if not self._checked:
            self._preflight(self._args(seed, gui=False))
        try:
            if self._running:
                libsumo.load(args)
            else:
                self._launch(args)
        except NetworkError as exc:
            raise SimulationError(str(exc)) from None
        except libsumo.TraCIException as exc:
            self._running = False
            raise SimulationError(f"SUMO failed to start with net {self.net}: {exc}") from None

    def _check_inputs(self) -> None:
        """Raise :class:`SimulationError` naming the first net or route file that is missing."""
        for path in [self.net, *self.route_files]:
            if not path.exists():
                raise SimulationError(f"SUMO input file not found: {path}")

    def _launch(self, args: list[str]) -> None:
        """Start a new SUMO (``sumo`` or ``sumo-gui``) with ``args``; this simulation owns it."""
        global _owner
        if self.gui and not os.environ.get("DISPLAY"):
            raise SimulationError("gui=True needs a display: set DISPLAY or run under Xvfb (xvfb-run ttc-sumo ...)")
        binary = sumo_binary("sumo-gui" if self.gui else "sumo")
        libsumo.start([binary, *args])
        self._running = True
        self._evicted = False
        _owner = self

    def clear(self) -> None:
        """Remove every vehicle at once without reloading: the network, SUMO's clock and its
        random number streams stay (ids may be added again right away)."""
        if not self._running:
            raise SimulationError("clear() needs a running simulation: call start() first")
        remove, vaporized = libsumo.vehicle.remove, libsumo.constants.REMOVE_VAPORIZED
        for vid in list(self._watched):
            self._unwatch(vid)
        for vid in libsumo.vehicle.getIDList():
            remove(vid, vaporized)
        libsumo.simulation.clearPending()

    def _taken_over(self) -> None:
        """Another simulation of this process starts: stop ours (SUMO is closed, nothing else
        of the other's is touched) and refuse to be driven until started again."""
        global _owner
        if self._running:
            try:
                libsumo.close()
            except libsumo.TraCIException:
                pass
        self._running = False
        self._evicted = True
        _owner = None
        log.warning("a second SUMO simulation started in this process: the first one was stopped")

    def check_live(self) -> None:
        """Raise :class:`SimulationError` if another simulation took SUMO over since our start."""
        if self._evicted:
            raise SimulationError(
                "another environment in this process started SUMO and stopped this one (libsumo runs one "
                "simulation per process): reset() this environment to start again, or run environments in "
                "subprocesses (e.g. stable_baselines3 SubprocVecEnv; RLlib: num_env_runners=N with "
                "num_envs_per_env_runner=1)"
            )

    def _preflight(self, args: list[str]) -> None:
        """Load the inputs once in a separate ``sumo`` process: libsumo crashes the whole
        Python process on some bad inputs (an empty net segfaults) instead of raising."""
        import subprocess

        binary = sumo_binary("sumo")
        proc = subprocess.run(
            [binary, *args, "--end", "0"],
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            detail = (proc.stderr or proc.stdout).strip().splitlines()
            why = detail[-1] if detail else f"sumo exited with code {proc.returncode} and no message"
            raise SimulationError(f"SUMO cannot load net {self.net} (routes {self.route_files}): {why}")
        self._checked = True

    def close(self) -> None:
        """Stop SUMO. Idempotent."""
        global _owner
        if self._running:
            try:
                if self.gui:
                    # sumo-gui closes only once its simulation has ended: with a static
                    # obstacle it never would, so empty the network first.
                    for vid in libsumo.vehicle.getIDList():
                        self.remove(vid)
                libsumo.close()
            finally:
                self._running = False
                if _owner is self:
                    _owner = None

    @property
    def running(self) -> bool:
        return self._running

    # -- stepping --------------------------------------------------------------------

    def step(self) -> list[tuple[str, str]]:
        """Advance one SUMO step; return the (collider, victim) pairs of that step."""
        _sumo_step()
        cols = libsumo.simulation.getCollisions()
        return [(c.collider, c.victim) for c in cols] if cols else []

    @property
    def time(self) -> float:
        return libsumo.simulation.getTime()

    # -- vehicles --------------------------------------------------------------------

    def add_vehicle(self, vid: str, route: str, vtype: str, lane: int, pos: float, speed: float) -> None:
        libsumo.vehicle.add(
            vid, route, vtype, depart="now", departLane=str(lane), departPos=f"{pos:.3f}", departSpeed=f"{speed:.3f}"
        )

    def vehicle_ids(self) -> tuple[str, ...]:
        return libsumo.vehicle.getIDList()

    def remove(self, vid: str) -> None:
        self._unwatch(vid)  # libsumo fails its next step on a subscription of a vaporised vehicle
        try:
            libsumo.vehicle.remove(vid, libsumo.constants.REMOVE_VAPORIZED)
        except libsumo.TraCIException:
            pass  # already gone (e.g. removed earlier in the same step)

    def watch(self, ids: Sequence[str]) -> None:
        """Read lane, lane position and speed of ``ids`` at every step from now on
        (:meth:`read_watched`; one libsumo call for all of them instead of three per vehicle)."""
        for vid in ids:
            if vid not in self._watched:
                libsumo.vehicle.subscribe(vid, _WATCHED_VARS)
                self._watched.add(vid)

    def _unwatch(self, vid: str) -> None:
        if vid in self._watched:
            self._watched.discard(vid)
            try:
                libsumo.vehicle.unsubscribe(vid)
            except libsumo.TraCIException:
                pass

    def read_watched(self) -> tuple[tuple[str, ...], list[str], np.ndarray, np.ndarray]:
        """Ids, lane ids, lane positions (front bumper, m) and speeds (m/s) of the watched
        vehicles still in the simulation, as of the last step."""
        res = libsumo.vehicle.getAllSubscriptionResults()
        ids = tuple(res)
        rows = [res[v] for v in ids]
        lanes = [r[_LANE] for r in rows]
        pos = np.array([r[_POS] for r in rows], dtype=float)
        speed = np.array([r[_SPEED] for r in rows], dtype=float)
        return ids, lanes, pos, speed

    def set_manual(self, vid: str) -> None:
        """Hand ``vid`` to the caller: SUMO's safety off, no autonomous lane changes."""
        libsumo.vehicle.setSpeedMode(vid, SPEED_MODE_UNSAFE)
        libsumo.vehicle.setLaneChangeMode(vid, LANE_CHANGE_MODE_MANUAL)

    def set_guarded(self, vid: str) -> None:
        """Hand ``vid`` to the caller with SUMO's safety on: ``setSpeed`` targets are capped at
        the safe speed, requested lane changes wait until they are safe for the others."""
        libsumo.vehicle.setSpeedMode(vid, SPEED_MODE_SAFE)
        libsumo.vehicle.setLaneChangeMode(vid, LANE_CHANGE_MODE_GUARDED)

    def set_sumo_driven(self, vid: str) -> None:
        """Give ``vid`` back to SUMO's own models with safety on."""
        libsumo.vehicle.setSpeed(vid, -1)
        libsumo.vehicle.setSpeedMode(vid, SPEED_MODE_DEFAULT)
        libsumo.vehicle.setLaneChangeMode(vid, LANE_CHANGE_MODE_DEFAULT)

    def bound_braking(self, vid: str, decel: float) -> None:
        """Never brake ``vid`` harder than ``decel`` (m/s^2), also when SUMO drives it (its
        ``emergencyDecel``: SUMO's hard bound)."""
        libsumo.vehicle.setEmergencyDecel(vid, decel)

    def set_tau(self, vid: str, tau: float) -> None:
        """``vid``'s car-following headway (s), which SUMO's lane changer grants it as a follower."""
        libsumo.vehicle.setTau(vid, tau)

    def hold_lane(self, vid: str, on: bool) -> None:
        """Switch SUMO's own lane changes of ``vid`` off (``on``) or back to SUMO's default."""
        libsumo.vehicle.setLaneChangeMode(vid, 0 if on else LANE_CHANGE_MODE_DEFAULT)

    def hold(self, vid: str) -> None:
        """Keep ``vid`` standing where it is (static obstacle)."""
        libsumo.vehicle.setSpeedMode(vid, 0)
        libsumo.vehicle.setLaneChangeMode(vid, 0)
        libsumo.vehicle.setSpeed(vid, 0.0)

    def set_speed(self, vid: str, speed: float) -> None:
        libsumo.vehicle.setSpeed(vid, speed)

    def change_lane(self, vid: str, lane_index: int, duration: float | None = None) -> None:
        """Request a change to ``lane_index`` of the current edge, tried at every step for
        ``duration`` s (default one step; under lane-change mode 0 it happens at once). A
        held request follows the lane across edges, not the index."""
        libsumo.vehicle.changeLane(vid, lane_index, self.step_length if duration is None else duration)

    def set_route(self, vid: str, edges: Sequence[str]) -> None:
        """Replace the route; ``edges[0]`` must be the vehicle's current edge."""
        libsumo.vehicle.setRoute(vid, list(edges))

    def set_color(self, vid: str, rgba: tuple[int, int, int, int]) -> None:
        libsumo.vehicle.setColor(vid, rgba)

    def read_lanes(self, ids: Sequence[str]) -> tuple[list[str], np.ndarray, np.ndarray]:
        """Lane id, lane position (front bumper, m) and speed (m/s) of ``ids``."""
        v = libsumo.vehicle
        get_lane, get_pos, get_speed = v.getLaneID, v.getLanePosition, v.getSpeed
        lanes = [get_lane(i) for i in ids]
        pos = np.array([get_pos(i) for i in ids], dtype=float)
        speed = np.array([get_speed(i) for i in ids], dtype=float)
        return lanes, pos, speed

    def following(self, ids: Sequence[str], dist: float) -> tuple[np.ndarray, list[str], np.ndarray, np.ndarray]:
        """Per vehicle of ``ids``: its speed, its leader in its lane along its route ("" if
        none within ``dist``), the gap to it (bumper to bumper minus the follower's
        ``minGap``, as SUMO reports it; ``inf`` if none) and the leader's speed."""
        v = libsumo.vehicle
        get_speed, get_leader = v.getSpeed, v.getLeader
        n = len(ids)
        speed, gap, lead_speed = np.empty(n), np.full(n, np.inf), np.zeros(n)
        leaders = [""] * n
        for k, i in enumerate(ids):
            speed[k] = get_speed(i)
            lead = get_leader(i, dist)
            if lead and lead[0]:
                leaders[k], gap[k], lead_speed[k] = lead[0], lead[1], get_speed(lead[0])
        return speed, leaders, gap, lead_speed

    def lane_position(self, vid: str) -> tuple[str, float]:
        """Lane id and lane position (front bumper, m) of one vehicle."""
        return libsumo.vehicle.getLaneID(vid), libsumo.vehicle.getLanePosition(vid)

    def secure_gap(self, vid: str, speed: float, leader_speed: float, leader_decel: float) -> float:
        """The gap (bumper to bumper minus ``vid``'s ``minGap``) that ``vid``'s own car-following
        model needs behind a leader (SUMO's ``getSecureGap``)."""
        return libsumo.vehicle.getSecureGap(vid, speed, leader_speed, leader_decel)

    def read_xy(self, ids: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Cartesian front-bumper position ``(n, 2)`` and heading (rad, 0 = +x, ccw) of ``ids``."""
        v = libsumo.vehicle
        xy = np.array([v.getPosition(i) for i in ids], dtype=float).reshape(len(ids), 2)
        # SUMO angles are navigational degrees: 0 = north, clockwise.
        ang = np.fromiter((v.getAngle(i) for i in ids), dtype=float, count=len(ids))
        return xy, np.radians(90.0 - ang)

    # -- GUI -------------------------------------------------------------------------

    def gui_track(self, vid: str) -> None:
        if self.gui:
            libsumo.gui.trackVehicle("View #0", vid)

    def gui_screenshot(self, path: Path, width: int = -1, height: int = -1) -> None:
        """Save the view to ``path``; written after the next :meth:`step`."""
        if self.gui:
            libsumo.gui.screenshot("View #0", str(path), width, height)

    def gui_zoom(self, zoom: float, center: tuple[float, float] | None = None) -> None:
        if self.gui:
            libsumo.gui.setZoom("View #0", zoom)
            if center is not None:
                libsumo.gui.setOffset("View #0", *center)
