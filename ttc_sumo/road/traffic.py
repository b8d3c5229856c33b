"""The scenario's vehicle types and routes as a SUMO route file (vehicles come at runtime)."""

from __future__ import annotations

from pathlib import Path

from lxml import etree

from ttc_sumo.road.network import AV_ROUTES, THROUGH_ROUTES
from ttc_sumo.road.scenario import Scenario, VehicleSpec

AV_COLOR = "0,200,0"  # the paper's figures: AVs green, environmental vehicles blue
ENV_COLOR = "30,90,255"
OBSTACLE_COLOR = "200,0,0"


def _vtype(root: etree._Element, vid: str, spec: VehicleSpec, color: str, **extra: str) -> None:
    etree.SubElement(
        root,
        "vType",
        id=vid,
        length=f"{spec.length}",
        minGap=f"{spec.min_gap}",
        accel=f"{spec.accel}",
        decel=f"{spec.decel}",
        emergencyDecel=f"{spec.emergency_decel}",
        maxSpeed=f"{spec.max_speed}",
        color=color,
        **extra,
    )


def write_route_file(scenario: Scenario, path: Path) -> Path:
    """vTypes ``av``, ``env``, ``obstacle_<k>`` and routes ``av_main``, ``av_ramp``,
    ``env_main``, ``env_ramp``, ``obstacle``."""
    root = etree.Element("routes")
    av = scenario.autonomous
    # sigma 0: when SUMO drives an AV (the 'sumo' reference policy) it drives perfectly.
    _vtype(
        root, "av", av.vehicle, AV_COLOR, sigma="0", speedFactor="1", carFollowModel="Krauss", laneChangeModel="LC2013"
    )
    env = scenario.environmental
    _vtype(
        root,
        "env",
        env.vehicle,
        ENV_COLOR,
        carFollowModel="IDM" if env.model == "idm" else "Krauss",
        laneChangeModel="LC2013",
        sigma=f"{env.sigma}",
        speedFactor=f"{env.speed_factor}",
        speedDev="0.1",
        **env.lane_change.sumo_attributes(),
    )
    for k, ob in enumerate(scenario.obstacles):
        spec = VehicleSpec(length=ob.length)
        _vtype(root, f"obstacle_{k}", spec, OBSTACLE_COLOR)
    for kind, routes in (("av", AV_ROUTES), ("env", THROUGH_ROUTES)):
        for origin, edges in routes.items():
            etree.SubElement(root, "route", id=f"{kind}_{origin}", edges=" ".join(edges))
    etree.SubElement(root, "route", id="obstacle", edges="main")
    etree.ElementTree(root).write(str(path), pretty_print=True, xml_declaration=True, encoding="UTF-8")
    return path
