"""Build the ramp-merge highway with SUMO's own tools (plain XML + ``netconvert``).

Geometry (x grows downstream, the main road lies on y = 0)::

                 upstream (2)        accel (3)        main (2)        decel (3)     downstream (2)
    main  ==================+================+================+================+==========
                           /  acceleration  |                 \\  deceleration \\
    onramp (1)  __________/   lane ends here                    lane            \\___ offramp (1)

* ``onramp`` joins lane 0 of ``accel``; lane 0 of ``accel`` has no successor: a vehicle
  must change to the main road before its end (the barrier).
* lane 0 of ``decel`` has no predecessor: it is entered by changing lanes and leads
  only to ``offramp``; lanes 1 and 2 continue on ``downstream``.

The net is built without internal links (vehicles cross a junction in one step), which
keeps the road frame of :mod:`ttc_sumo.state.snapshot` a plain ``s = x`` on the main road.
``netgenerate`` builds the straight multi-lane road used by the adapter tests.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from lxml import etree
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat

from ttc_sumo.road.data import shipped_dir

log = logging.getLogger(__name__)

EDGE_ROLES = ("upstream", "onramp", "accel", "main", "decel", "offramp", "downstream")
"""Edge ids every ramp-merge net must contain (also required of user-supplied nets)."""

AV_ROUTES = {
    "main": ("upstream", "accel", "main", "decel", "offramp"),
    "ramp": ("onramp", "accel", "main", "decel", "offramp"),
}
THROUGH_ROUTES = {
    "main": ("upstream", "accel", "main", "decel", "downstream"),
    "ramp": ("onramp", "accel", "main", "decel", "downstream"),
}
NET_NAME = "ramp_merge"


class NetworkError(RuntimeError):
    """A SUMO tool is missing or failed, or a net lacks what the env needs."""


class RampGeometry(BaseModel):
    """Lengths (m) and speed limits (m/s) of the ramp-merge highway."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    upstream_length: PositiveFloat = Field(300.0, description="main road before the merge")
    ramp_length: PositiveFloat = Field(200.0, description="one-lane on-ramp")
    accel_length: PositiveFloat = Field(150.0, description="acceleration lane (ends)")
    main_length: PositiveFloat = Field(300.0, description="between the lanes")
    decel_length: PositiveFloat = Field(150.0, description="deceleration lane")
    offramp_length: PositiveFloat = Field(100.0, description="one-lane off-ramp")
    downstream_length: PositiveFloat = Field(200.0, description="main road after the exit")
    main_speed: PositiveFloat = Field(33.33, description="main road speed limit")
    ramp_speed: PositiveFloat = Field(25.0, description="on/off-ramp speed limit")
    lane_width: float = Field(3.2, ge=2.5, le=5.0)
    ramp_angle_deg: float = Field(8.0, gt=0.0, lt=45.0, description="ramp angle to the main road")

    def key(self) -> str:
        """Short stable hash of the geometry (names the cached net)."""
        blob = json.dumps(self.model_dump(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:12]


@dataclass(frozen=True)
class NetworkFiles:
    """Files of one built network."""

    directory: Path
    net: Path
    sumocfg: Path | None = None


def sumo_binary(name: str) -> str:
    """Path of a SUMO executable (``sumo``, ``sumo-gui``, ``netconvert``, ...).

    The eclipse-sumo wheel's own binary first (its ``bin/``; importing the wheel sets
    ``SUMO_HOME``, which its binaries read), then its entry point next to the running Python,
    then ``PATH``. The binary rather than the entry point: that is a Python wrapper process
    around it, which a kill would stop and leave SUMO running (and it prints a traceback on
    Ctrl-C).
    """
    import sys

    with contextlib.suppress(ImportError):
        import sumo  # the eclipse-sumo wheel

        for exe in (name, f"{name}.exe"):
            if (binary := Path(sumo.SUMO_HOME) / "bin" / exe).is_file():
                return str(binary)
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if found is None:
        raise NetworkError(
            f"SUMO executable '{name}' not found. Install SUMO with `pip install eclipse-sumo` "
            "(it ships sumo, sumo-gui, netconvert and netgenerate)."
        )
    return found


def _run(cmd: list[str], cwd: Path | None = None) -> None:
    log.debug("running %s", " ".join(cmd))
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        raise NetworkError(f"{Path(cmd[0]).name} failed ({proc.returncode}): {proc.stderr.strip()}")


def _write(tree: etree._Element, path: Path) -> None:
    etree.ElementTree(tree).write(str(path), pretty_print=True, xml_declaration=True, encoding="UTF-8")


def plain_xml(geometry: RampGeometry) -> tuple[etree._Element, etree._Element, etree._Element]:
    """Nodes, edges and connections of the ramp-merge road as plain-XML trees."""
    g = geometry
    x_merge = g.upstream_length
    x_accel_end = x_merge + g.accel_length
    x_exit = x_accel_end + g.main_length
    x_diverge = x_exit + g.decel_length
    x_end = x_diverge + g.downstream_length
    a = math.radians(g.ramp_angle_deg)
    nodes = {
        "n_start": (0.0, 0.0),
        "n_merge": (x_merge, 0.0),
        "n_accel_end": (x_accel_end, 0.0),
        "n_exit": (x_exit, 0.0),
        "n_diverge": (x_diverge, 0.0),
        "n_end": (x_end, 0.0),
    }
    # Ramps meet the outer lane parallel to it over a short straight tail, so that the
    # junctions stay small and a ramp lane continues the auxiliary lane smoothly.
    y_aux = -2.5 * g.lane_width
    tail = min(30.0, 0.3 * g.ramp_length), min(30.0, 0.3 * g.offramp_length)
    on_diag, off_diag = g.ramp_length - tail[0], g.offramp_length - tail[1]
    ramp_shape = [
        (x_merge - tail[0] - on_diag * math.cos(a), y_aux - on_diag * math.sin(a)),
        (x_merge - tail[0], y_aux),
        (x_merge, y_aux),
    ]
    off_shape = [
        (x_diverge, y_aux),
        (x_diverge + tail[1], y_aux),
        (x_diverge + tail[1] + off_diag * math.cos(a), y_aux - off_diag * math.sin(a)),
    ]
    nodes["n_ramp_start"] = ramp_shape[0]
    nodes["n_offramp_end"] = off_shape[-1]
    shapes = {"onramp": ramp_shape, "offramp": off_shape}
    nod = etree.Element("nodes")
    for nid, (x, y) in nodes.items():
        etree.SubElement(nod, "node", id=nid, x=f"{x:.2f}", y=f"{y:.2f}", type="priority")

    edges = [
        ("upstream", "n_start", "n_merge", 2, g.main_speed),
        ("onramp", "n_ramp_start", "n_merge", 1, g.ramp_speed),
        ("accel", "n_merge", "n_accel_end", 3, g.main_speed),
        ("main", "n_accel_end", "n_exit", 2, g.main_speed),
        ("decel", "n_exit", "n_diverge", 3, g.main_speed),
        ("offramp", "n_diverge", "n_offramp_end", 1, g.ramp_speed),
        ("downstream", "n_diverge", "n_end", 2, g.main_speed),
    ]
    edg = etree.Element("edges")
    for eid, frm, to, lanes, speed in edges:
        attrs = dict(id=eid, to=to, numLanes=str(lanes), speed=f"{speed:.2f}")
        attrs["from"] = frm
        attrs["width"] = f"{g.lane_width:.2f}"
        e = etree.SubElement(edg, "edge", **attrs)
        if eid in shapes:
            e.set("spreadType", "center")
            e.set("shape", " ".join(f"{x:.2f},{y:.2f}" for x, y in shapes[eid]))

    con = etree.Element("connections")
    links = [
        ("upstream", 0, "accel", 1),
        ("upstream", 1, "accel", 2),
        ("onramp", 0, "accel", 0),
        ("accel", 1, "main", 0),
        ("accel", 2, "main", 1),
        ("main", 0, "decel", 1),
        ("main", 1, "decel", 2),
        ("decel", 0, "offramp", 0),
        ("decel", 1, "downstream", 0),
        ("decel", 2, "downstream", 1),
    ]
    for frm, fl, to, tl in links:
        attrs = {"from": frm, "to": to, "fromLane": str(fl), "toLane": str(tl)}
        etree.SubElement(con, "connection", **attrs)
    return nod, edg, con


def build_ramp_net(geometry: RampGeometry, out_dir: str | os.PathLike[str], name: str = NET_NAME) -> NetworkFiles:
    """Write plain XML, ``<name>.net.xml`` (via netconvert) and a ``.sumocfg`` to ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    nod, edg, con = plain_xml(geometry)
    paths = {k: out / f"{name}.{k}.xml" for k in ("nod", "edg", "con")}
    for tree, key in ((nod, "nod"), (edg, "edg"), (con, "con")):
        _write(tree, paths[key])
    net = out / f"{name}.net.xml"
    # Relative names (run in out_dir): the net's header then names no absolute paths.
    _run(
        [
            sumo_binary("netconvert"),
            "--node-files",
            paths["nod"].name,
            "--edge-files",
            paths["edg"].name,
            "--connection-files",
            paths["con"].name,
            "--output-file",
            net.name,
            "--no-internal-links",
            "true",
            "--no-turnarounds",
            "true",
            "--offset.disable-normalization",
            "true",
            "--output.original-names",
            "false",
            "--no-warnings",
            "true",
        ],
        cwd=out,
    )
    (out / "geometry.json").write_text(json.dumps(geometry.model_dump(), indent=2, sort_keys=True) + "\n")
    cfg = write_sumocfg(out, name, net)
    return NetworkFiles(out, net, cfg)


def write_sumocfg(out: Path, name: str, net: Path) -> Path:
    """A ``.sumocfg`` with a demo flow on every route, so that sumo-gui shows traffic."""
    rou = etree.Element("routes")
    etree.SubElement(rou, "vType", id="demo_av", color="0,200,0", speedFactor="1.0")
    etree.SubElement(rou, "vType", id="demo_env", color="30,90,255")
    for kind, routes in (("av", AV_ROUTES), ("env", THROUGH_ROUTES)):
        for origin, edges in routes.items():
            rid = f"{kind}_{origin}"
            etree.SubElement(rou, "route", id=rid, edges=" ".join(edges))
            etree.SubElement(
                rou,
                "flow",
                id=f"demo_{rid}",
                type=f"demo_{kind}",
                route=rid,
                begin="0",
                end="300",
                vehsPerHour="400",
                departLane="best",
                departSpeed="max",
            )
    rou_path = out / f"{name}.demo.rou.xml"
    _write(rou, rou_path)
    cfg = etree.Element("configuration")
    inp = etree.SubElement(cfg, "input")
    etree.SubElement(inp, "net-file", value=net.name)
    etree.SubElement(inp, "route-files", value=rou_path.name)
    time = etree.SubElement(cfg, "time")
    etree.SubElement(time, "step-length", value="0.1")
    path = out / f"{name}.sumocfg"
    _write(cfg, path)
    return path


def build_straight_net(
    out_dir: str | os.PathLike[str], length: float = 500.0, lanes: int = 2, speed: float = 33.33
) -> Path:
    """A straight ``lanes``-lane road ``A0B0`` of ``length`` m built with ``netgenerate``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    net = out / "straight.net.xml"
    _run(
        [
            sumo_binary("netgenerate"),
            "--grid",
            "--grid.x-number",
            "2",
            "--grid.y-number",
            "1",
            "--grid.x-length",
            f"{length}",
            "--default.lanenumber",
            str(lanes),
            "--default.speed",
            f"{speed}",
            "--no-internal-links",
            "true",
            "--no-turnarounds",
            "true",
            "--output-file",
            str(net),
        ]
    )
    return net


def shipped_nets_dir() -> Path:
    """The committed ``sumo_nets/`` directory (mapped to ``ttc_sumo.sumo_nets`` when installed)."""
    return shipped_dir("sumo_nets")


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "ttc_sumo" / "nets"


def ensure_ramp_net(geometry: RampGeometry) -> NetworkFiles:
    """The net for ``geometry``: a committed one from ``sumo_nets/`` if its geometry matches,
    otherwise built once into the user cache (``$XDG_CACHE_HOME/ttc_sumo/nets/<hash>``)."""
    wanted = geometry.model_dump()
    shipped = shipped_nets_dir()
    for gfile in sorted(shipped.glob("*/geometry.json")):
        if json.loads(gfile.read_text()) == wanted:
            d = gfile.parent
            return NetworkFiles(d, d / f"{NET_NAME}.net.xml", d / f"{NET_NAME}.sumocfg")
    target = cache_dir() / geometry.key()
    net = target / f"{NET_NAME}.net.xml"
    if not net.exists():
        log.info("building ramp-merge net into %s", target)
        tmp = target.with_name(target.name + f".tmp{os.getpid()}")
        build_ramp_net(geometry, tmp)
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            tmp.rename(target)
        except OSError:  # another process won the race; use its copy
            shutil.rmtree(tmp, ignore_errors=True)
    return NetworkFiles(target, net, target / f"{NET_NAME}.sumocfg")


def check_net_roles(net: Path) -> None:
    """Raise :class:`NetworkError` naming what a user net lacks to be a ramp-merge net."""
    import sumolib

    if not net.exists():
        raise NetworkError(f"net file not found: {net}")
    try:
        n = sumolib.net.readNet(str(net))
    except Exception as exc:  # sumolib raises plain xml errors
        raise NetworkError(f"cannot read net file {net}: {exc}") from exc
    missing = [e for e in EDGE_ROLES if not n.hasEdge(e)]
    if missing:
        raise NetworkError(f"net {net} lacks the ramp-merge edges {missing}; see ttc_sumo.road.network")
    want = {"upstream": 2, "onramp": 1, "accel": 3, "main": 2, "decel": 3, "offramp": 1, "downstream": 2}
    for eid, lanes in want.items():
        got = n.getEdge(eid).getLaneNumber()
        if got != lanes:
            raise NetworkError(f"net {net}: edge '{eid}' has {got} lanes, expected {lanes}")
