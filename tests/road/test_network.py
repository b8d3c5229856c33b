"""The generated road: committed nets do not drift; the topology is the ramp-merge one."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import sumolib
from lxml import etree

from ttc_sumo.road.network import (
    NetworkError,
    RampGeometry,
    build_ramp_net,
    build_straight_net,
    check_net_roles,
    ensure_ramp_net,
    shipped_nets_dir,
)
from ttc_sumo.road.scenario import load_scenario, shipped_scenarios


def _canonical(path: Path) -> bytes:
    """The XML without comments (netconvert's header carries a timestamp)."""
    tree = etree.parse(str(path), etree.XMLParser(remove_comments=True, remove_blank_text=True))
    return etree.tostring(tree, method="c14n")


@pytest.mark.sumo
def test_committed_nets_do_not_drift(tmp_path):
    dirs = sorted(p.parent for p in shipped_nets_dir().glob("*/geometry.json"))
    assert dirs, "no committed nets under sumo_nets/"
    for d in dirs:
        geometry = RampGeometry(**json.loads((d / "geometry.json").read_text()))
        fresh = build_ramp_net(geometry, tmp_path / d.name)
        for committed in sorted(d.glob("*.xml")) + sorted(d.glob("*.sumocfg")):
            regenerated = fresh.directory / committed.name
            assert regenerated.exists(), f"{committed.name} is no longer generated"
            assert _canonical(committed) == _canonical(regenerated), (
                f"{committed} drifted from its generator; run `ttc-sumo netgen --scenario simple --out {d}`"
            )


@pytest.mark.sumo
def test_shipped_scenarios_use_committed_nets():
    for name in shipped_scenarios():
        files = ensure_ramp_net(load_scenario(name).network)
        assert files.directory.parent == shipped_nets_dir(), name


@pytest.mark.sumo
def test_ramp_topology(tmp_path):
    files = build_ramp_net(RampGeometry(), tmp_path)
    net = sumolib.net.readNet(str(files.net))
    lanes = {e.getID(): e.getLaneNumber() for e in net.getEdges()}
    assert lanes == {"upstream": 2, "onramp": 1, "accel": 3, "main": 2, "decel": 3, "offramp": 1, "downstream": 2}
    accel = net.getEdge("accel")
    # the acceleration lane (index 0) ends: no successor; the main lanes go on
    assert accel.getLane(0).getOutgoing() == []
    assert {c.getToLane().getID() for c in accel.getLane(1).getOutgoing()} == {"main_0"}
    decel = net.getEdge("decel")
    assert [c.getToLane().getID() for c in decel.getLane(0).getOutgoing()] == ["offramp_0"]
    assert decel.getLane(0).getIncoming() == []  # entered only by changing lanes
    assert net.getEdge("onramp").getLane(0).getOutgoing()[0].getToLane().getID() == "accel_0"
    # lengths as asked, speed limits as asked
    assert accel.getLength() == pytest.approx(150.0)
    assert net.getEdge("main").getSpeed() == pytest.approx(33.33)
    assert net.getEdge("onramp").getSpeed() == pytest.approx(25.0)
    # the sumocfg names the net and a demo route file that exist
    cfg = etree.parse(str(files.sumocfg))
    for tag in ("net-file", "route-files"):
        assert (tmp_path / cfg.find(f".//{tag}").get("value")).exists()


@pytest.mark.sumo
def test_netgenerate_straight_road(tmp_path):
    net = sumolib.net.readNet(str(build_straight_net(tmp_path, length=300, lanes=3)))
    edge = net.getEdge("A0B0")
    assert edge.getLaneNumber() == 3 and edge.getLength() == pytest.approx(300.0)


def test_user_net_missing_edges_is_named(tmp_path):
    net = build_straight_net(tmp_path)
    with pytest.raises(NetworkError, match="lacks the ramp-merge edges"):
        check_net_roles(net)
    with pytest.raises(NetworkError, match="not found"):
        check_net_roles(tmp_path / "nope.net.xml")
