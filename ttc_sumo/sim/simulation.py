"""The one adapter that owns SUMO: starting, stepping and reading a simulation.

libsumo (SUMO linked into this process, the fast path) runs a single simulation per process,
and a second ``libsumo.start`` silently replaces the first. So each :class:`SumoSimulation`
picks a backend when it launches SUMO (``backend``):

* ``"auto"`` (default): libsumo if no other live simulation of this process holds it, else
  SUMO's ``traci`` package, the same API over a socket to a ``sumo`` process of its own. Any
  number of envs then run side by side in one process (Gymnasium ``SyncVectorEnv``, SB3
  ``DummyVecEnv``, an in-process evaluation env), with the same episodes bit for bit (tested);
  a TraCI env steps several times slower (``benchmarks/backends.py``), so the first env keeps
  libsumo and parallel training stays on subprocess vector envs. sumo-gui always runs as its
  own process over TraCI under ``"auto"`` (libsumo's in-process GUI now and then hung on close).
* ``"libsumo"``: always libsumo. A simulation that starts while another one holds it takes
  SUMO over: the other is stopped and refuses to be driven (:meth:`SumoSimulation.check_live`
  raises, naming the fix) until it is started again, which takes SUMO back.
* ``"traci"``: always a ``sumo`` process over TraCI.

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
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from ttc_sumo.road.network import NetworkError, sumo_binary
from ttc_sumo.sim.errors import SimulationError  # raised here; defined without libsumo (the CLI catches it)

log = logging.getLogger(__name__)

# libsumo prints a warning to stdout on import when pyarrow (e.g. from ray[rllib]) has another
# version than the Arrow it was built with; it uses Arrow only to write Parquet outputs, which
# nothing here asks for. Keep stdout clean for our output (--version, tables) and log it.
with contextlib.redirect_stdout(io.StringIO()) as _said:
    import libsumo
    import traci  # libsumo imports it too (and rebinds its TraCIException: see _TRACI_ERROR)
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
_VAPORIZED = libsumo.constants.REMOVE_VAPORIZED
# what either backend raises for a refused command, or (TraCI) a lost connection. libsumo's import
# rebinds traci.exceptions.TraCIException to its own class; traci's modules raise the original.
_TRACI_ERROR = traci.connection.TraCIException
_SUMO_ERRORS = (libsumo.TraCIException, _TRACI_ERROR, traci.exceptions.FatalTraCIError)

Backend = Literal["auto", "libsumo", "traci"]
BACKENDS: tuple[str, ...] = get_args(Backend)

_owner: SumoSimulation | None = None  # the simulation holding libsumo, if any
# libsumo's own step without its Python step-listener dispatch (~1-2 us of a ~25 us step;
# nothing here registers listeners); the public one where a libsumo lacks it.
_libsumo_step = getattr(libsumo, "_libsumo_step", libsumo.simulation.step)


def _traci_connect(cmd: list[str], tries: int = 3) -> tuple[Any, subprocess.Popen]:
    """Start ``cmd`` as a TraCI server on a free port and connect to it (``traci.start`` polls
    once a second and prints each retry to stdout; here every 20 ms, silently); returns the
    connection and the SUMO process."""
    from sumolib.miscutils import getFreeSocketPort

    for attempt in range(tries):
        port = getFreeSocketPort()
        # SUMO's own messages would land in our stdout (--json, tables); its errors go to stderr
        proc = subprocess.Popen([*cmd, "--remote-port", str(port)], stdout=subprocess.DEVNULL)
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                return traci.connect(port, numRetries=1000, proc=proc, waitBetweenRetries=0.02), proc
        except _TRACI_ERROR:  # it exited: e.g. another process took the port first
            if attempt == tries - 1:
                raise
    raise AssertionError("unreachable")


class SumoSimulation:
    """A SUMO run driven through libsumo or, for a second one in a process, TraCI.

    Args:
        net: the ``.net.xml``.
        route_files: route files with vTypes and routes (vehicles are added at runtime).
        step_length: SUMO step (s).
        gui: run ``sumo-gui`` instead of ``sumo`` (needs a display, e.g. Xvfb).
        gui_delay: ms sumo-gui waits per step so that people can watch.
        extra_args: more SUMO options, e.g. ``["--fcd-output", "fcd.xml"]``.
        backend: ``"auto"``, ``"libsumo"`` or ``"traci"`` (the module docstring).
    """

    def __init__(
        self,
        net: Path,
        route_files: Sequence[Path] = (),
        step_length: float = 0.1,
        gui: bool = False,
        gui_delay: float = 50.0,
        extra_args: Sequence[str] = (),
        backend: Backend = "auto",
    ) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
        self.backend = backend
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
        self._api: Any = libsumo  # the libsumo module or a traci Connection: the same domains
        self._step_once: Any = _libsumo_step
        self._proc: subprocess.Popen | None = None  # the SUMO process of a TraCI run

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
        self._check_inputs()
        self._watched = set()  # a (re)load drops SUMO's subscriptions
        args = self._args(seed) + list(extra_args)
        if not self._checked:
            self._preflight(self._args(seed, gui=False))
        try:
            if self._running:
                self._api.load(args)
            else:
                self._launch(args)
        except NetworkError as exc:
            raise SimulationError(str(exc)) from None
        except _SUMO_ERRORS as exc:
            self._running = False
            raise SimulationError(f"SUMO failed to start with net {self.net}: {exc}") from None

    def _check_inputs(self) -> None:
        """Raise :class:`SimulationError` naming the first net or route file that is missing."""
        for path in [self.net, *self.route_files]:
            if not path.exists():
                raise SimulationError(f"SUMO input file not found: {path}")

    def _launch(self, args: list[str]) -> None:
        """Start a new SUMO (``sumo`` or ``sumo-gui``) with ``args`` on this simulation's backend."""
        global _owner
        if self.gui and not os.environ.get("DISPLAY"):
            raise SimulationError("gui=True needs a display: set DISPLAY or run under Xvfb (xvfb-run ttc-sumo ...)")
        binary = sumo_binary("sumo-gui" if self.gui else "sumo")
        # sumo-gui under "auto" runs in its own process over TraCI: libsumo's in-process GUI
        # thread hung libsumo.close() now and then (CI: 1 of ~30 GUI replays, in a futex), and
        # a process, unlike a thread, can be stopped when it does not quit (close())
        if self.backend == "traci" or (self.backend == "auto" and (self.gui or _owner not in (None, self))):
            self._api, self._proc = _traci_connect([binary, *args])
            self._step_once = self._api.simulationStep
        else:
            if _owner is not None and _owner is not self:
                _owner._taken_over()
            libsumo.start([binary, *args])
            self._api, self._step_once, self._proc = libsumo, _libsumo_step, None
            _owner = self
        self._running = True
        self._evicted = False

    @property
    def uses(self) -> str:
        """The backend driving SUMO now: ``"libsumo"`` or ``"traci"`` (``""`` before the first start)."""
        if not self._running:
            return ""
        return "libsumo" if self._api is libsumo else "traci"

    def clear(self) -> None:
        """Remove every vehicle at once without reloading: the network, SUMO's clock and its
        random number streams stay (ids may be added again right away)."""
        if not self._running:
            raise SimulationError("clear() needs a running simulation: call start() first")
        remove, vaporized = self._api.vehicle.remove, _VAPORIZED
        for vid in list(self._watched):
            self._unwatch(vid)
        for vid in self._api.vehicle.getIDList():
            remove(vid, vaporized)
        self._api.simulation.clearPending()

    def _taken_over(self) -> None:
        """Another simulation of this process starts: stop ours (SUMO is closed, nothing else
        of the other's is touched) and refuse to be driven until started again."""
        global _owner
        if self._running:
            try:
                libsumo.close()
            except _SUMO_ERRORS:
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
                    for vid in self._api.vehicle.getIDList():
                        self.remove(vid)
                if self._proc is None:
                    self._api.close()
                else:
                    self._api.close(wait=False)
            except _SUMO_ERRORS as exc:  # e.g. a TraCI sumo that is gone already: nothing left to stop
                log.debug("closing SUMO: %s", exc)
            finally:
                self._running = False
                if _owner is self:
                    _owner = None
                self._reap()

    def _reap(self, timeout: float = 30.0) -> None:
        """Wait for a TraCI SUMO process to exit after close; kill it if it does not."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            log.warning("SUMO (pid %d) did not exit %.0f s after close: killed", proc.pid, timeout)
            proc.kill()
            proc.wait()

    @property
    def running(self) -> bool:
        return self._running

    # -- stepping --------------------------------------------------------------------

    def step(self) -> list[tuple[str, str]]:
        """Advance one SUMO step; return the (collider, victim) pairs of that step."""
        self._step_once()
        cols = self._api.simulation.getCollisions()
        return [(c.collider, c.victim) for c in cols] if cols else []

    @property
    def time(self) -> float:
        return self._api.simulation.getTime()

    # -- vehicles --------------------------------------------------------------------

    def add_vehicle(self, vid: str, route: str, vtype: str, lane: int, pos: float, speed: float) -> None:
        self._api.vehicle.add(
            vid, route, vtype, depart="now", departLane=str(lane), departPos=f"{pos:.3f}", departSpeed=f"{speed:.3f}"
        )

    def vehicle_ids(self) -> tuple[str, ...]:
        return self._api.vehicle.getIDList()

    def remove(self, vid: str) -> None:
        self._unwatch(vid)  # libsumo fails its next step on a subscription of a vaporised vehicle
        try:
            self._api.vehicle.remove(vid, _VAPORIZED)
        except _SUMO_ERRORS:
            pass  # already gone (e.g. removed earlier in the same step)

    def watch(self, ids: Sequence[str]) -> None:
        """Read lane, lane position and speed of ``ids`` at every step from now on
        (:meth:`read_watched`; one libsumo call for all of them instead of three per vehicle)."""
        for vid in ids:
            if vid not in self._watched:
                self._api.vehicle.subscribe(vid, _WATCHED_VARS)
                self._watched.add(vid)

    def _unwatch(self, vid: str) -> None:
        if vid in self._watched:
            self._watched.discard(vid)
            try:
                self._api.vehicle.unsubscribe(vid)
            except _SUMO_ERRORS:
                pass

    def read_watched(self) -> tuple[tuple[str, ...], list[str], np.ndarray, np.ndarray]:
        """Ids, lane ids, lane positions (front bumper, m) and speeds (m/s) of the watched
        vehicles still in the simulation, as of the last step."""
        res = self._api.vehicle.getAllSubscriptionResults()
        ids = tuple(res)
        rows = [res[v] for v in ids]
        lanes = [r[_LANE] for r in rows]
        pos = np.array([r[_POS] for r in rows], dtype=float)
        speed = np.array([r[_SPEED] for r in rows], dtype=float)
        return ids, lanes, pos, speed

    def set_manual(self, vid: str) -> None:
        """Hand ``vid`` to the caller: SUMO's safety off, no autonomous lane changes."""
        self._api.vehicle.setSpeedMode(vid, SPEED_MODE_UNSAFE)
        self._api.vehicle.setLaneChangeMode(vid, LANE_CHANGE_MODE_MANUAL)

    def set_guarded(self, vid: str) -> None:
        """Hand ``vid`` to the caller with SUMO's safety on: ``setSpeed`` targets are capped at
        the safe speed, requested lane changes wait until they are safe for the others."""
        self._api.vehicle.setSpeedMode(vid, SPEED_MODE_SAFE)
        self._api.vehicle.setLaneChangeMode(vid, LANE_CHANGE_MODE_GUARDED)

    def set_sumo_driven(self, vid: str) -> None:
        """Give ``vid`` back to SUMO's own models with safety on."""
        self._api.vehicle.setSpeed(vid, -1)
        self._api.vehicle.setSpeedMode(vid, SPEED_MODE_DEFAULT)
        self._api.vehicle.setLaneChangeMode(vid, LANE_CHANGE_MODE_DEFAULT)

    def bound_braking(self, vid: str, decel: float) -> None:
        """Never brake ``vid`` harder than ``decel`` (m/s^2), also when SUMO drives it (its
        ``emergencyDecel``: SUMO's hard bound)."""
        self._api.vehicle.setEmergencyDecel(vid, decel)

    def set_tau(self, vid: str, tau: float) -> None:
        """``vid``'s car-following headway (s), which SUMO's lane changer grants it as a follower."""
        self._api.vehicle.setTau(vid, tau)

    def hold_lane(self, vid: str, on: bool) -> None:
        """Switch SUMO's own lane changes of ``vid`` off (``on``) or back to SUMO's default."""
        self._api.vehicle.setLaneChangeMode(vid, 0 if on else LANE_CHANGE_MODE_DEFAULT)

    def hold(self, vid: str) -> None:
        """Keep ``vid`` standing where it is (static obstacle)."""
        self._api.vehicle.setSpeedMode(vid, 0)
        self._api.vehicle.setLaneChangeMode(vid, 0)
        self._api.vehicle.setSpeed(vid, 0.0)

    def set_speed(self, vid: str, speed: float) -> None:
        self._api.vehicle.setSpeed(vid, speed)

    def change_lane(self, vid: str, lane_index: int, duration: float | None = None) -> None:
        """Request a change to ``lane_index`` of the current edge, tried at every step for
        ``duration`` s (default one step; under lane-change mode 0 it happens at once). A
        held request follows the lane across edges, not the index."""
        self._api.vehicle.changeLane(vid, lane_index, self.step_length if duration is None else duration)

    def set_route(self, vid: str, edges: Sequence[str]) -> None:
        """Replace the route; ``edges[0]`` must be the vehicle's current edge."""
        self._api.vehicle.setRoute(vid, list(edges))

    def set_color(self, vid: str, rgba: tuple[int, int, int, int]) -> None:
        self._api.vehicle.setColor(vid, rgba)

    def read_lanes(self, ids: Sequence[str]) -> tuple[list[str], np.ndarray, np.ndarray]:
        """Lane id, lane position (front bumper, m) and speed (m/s) of ``ids``."""
        v = self._api.vehicle
        get_lane, get_pos, get_speed = v.getLaneID, v.getLanePosition, v.getSpeed
        lanes = [get_lane(i) for i in ids]
        pos = np.array([get_pos(i) for i in ids], dtype=float)
        speed = np.array([get_speed(i) for i in ids], dtype=float)
        return lanes, pos, speed

    def following(self, ids: Sequence[str], dist: float) -> tuple[np.ndarray, list[str], np.ndarray, np.ndarray]:
        """Per vehicle of ``ids``: its speed, its leader in its lane along its route ("" if
        none within ``dist``), the gap to it (bumper to bumper minus the follower's
        ``minGap``, as SUMO reports it; ``inf`` if none) and the leader's speed."""
        v = self._api.vehicle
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
        return self._api.vehicle.getLaneID(vid), self._api.vehicle.getLanePosition(vid)

    def secure_gap(self, vid: str, speed: float, leader_speed: float, leader_decel: float) -> float:
        """The gap (bumper to bumper minus ``vid``'s ``minGap``) that ``vid``'s own car-following
        model needs behind a leader (SUMO's ``getSecureGap``)."""
        return self._api.vehicle.getSecureGap(vid, speed, leader_speed, leader_decel)

    def read_xy(self, ids: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Cartesian front-bumper position ``(n, 2)`` and heading (rad, 0 = +x, ccw) of ``ids``."""
        v = self._api.vehicle
        xy = np.array([v.getPosition(i) for i in ids], dtype=float).reshape(len(ids), 2)
        # SUMO angles are navigational degrees: 0 = north, clockwise.
        ang = np.fromiter((v.getAngle(i) for i in ids), dtype=float, count=len(ids))
        return xy, np.radians(90.0 - ang)

    # -- GUI -------------------------------------------------------------------------

    def gui_track(self, vid: str) -> None:
        if self.gui:
            self._api.gui.trackVehicle("View #0", vid)

    def gui_screenshot(self, path: Path, width: int = -1, height: int = -1) -> None:
        """Save the view to ``path``; written after the next :meth:`step`."""
        if self.gui:
            self._api.gui.screenshot("View #0", str(path), width, height)

    def gui_center(self, center: tuple[float, float]) -> None:
        """Centre the view on ``center`` (x, y in m)."""
        if self.gui:
            self._api.gui.setOffset("View #0", *center)

    def gui_zoom(self, zoom: float, center: tuple[float, float] | None = None) -> None:
        if self.gui:
            self._api.gui.setZoom("View #0", zoom)
            if center is not None:
                self.gui_center(center)
