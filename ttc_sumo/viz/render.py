"""Top-down ``rgb_array`` frames of a SUMO net and its vehicles, without ``sumo-gui``.

The static road (green background, grey asphalt per lane and junction, white dashed
separators between the lanes of an edge) is drawn once when the renderer is built; each
:meth:`TopDownRenderer.render` copies it and draws the vehicles as rotated rectangles
with Pillow's ``ImageDraw``.

Coordinates are SUMO's Cartesian metres (x east, y north). Vehicle positions are front
bumpers, as SUMO reports them; headings are mathematical (radians, 0 = +x, counter-
clockwise), see :func:`sumo_angle_to_heading` for SUMO's navigation angle.

View fitting: the requested view (default: every lane and junction plus ``margin``
metres) is *expanded* about its centre to the frame's aspect ratio, so a metre has the
same length in x and y and the whole request is in frame; the extra area is drawn as
background, not as black bars. :attr:`TopDownRenderer.view` is the expanded view.

Small scales: the whole default ramp net in an 800 x 200 frame is ~0.7 px/m, so a car
would be 3 x 1 px. Vehicles are therefore drawn at least ``min_vehicle_px`` pixels long
and wide (grown about their centre); pass ``min_vehicle_px=0`` for exact footprints, or
a smaller ``view`` to zoom in (:meth:`TopDownRenderer.set_view`, e.g. to follow an ego).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

AV_GREEN = (0, 200, 0)
"""Autonomous (controlled) vehicles."""
ENV_BLUE = (30, 90, 255)
"""Environmental (SUMO-driven) vehicles."""
OBSTACLE_RED = (200, 0, 0)
"""Obstacles / stopped vehicles."""
SCS_ORANGE = (255, 140, 0)
"""AVs whose action the safety layer (SCS or shield) replaced at this decision."""
BRAKED_MAGENTA = (230, 0, 230)
"""AVs the shield braked between decisions (during the last decision period)."""
LEGEND: tuple[tuple[str, tuple[int, int, int]], ...] = (
    ("AV", AV_GREEN),
    ("background", ENV_BLUE),
    ("obstacle", OBSTACLE_RED),
    ("replaced by the safety layer", SCS_ORANGE),
    ("braked by the shield", BRAKED_MAGENTA),
)
"""What the colours mean, as the annotated frames' legend shows it."""
LEGEND_PX = 22
"""Height of the legend band at the top of an annotated frame."""
LABEL_WHITE = (245, 245, 245)

BACKGROUND_GREEN = (70, 120, 60)
ASPHALT_GREY = (95, 95, 95)
MARKING_WHITE = (235, 235, 235)

View = tuple[float, float, float, float]


def sumo_angle_to_heading(angle_deg: np.ndarray | float) -> np.ndarray:
    """SUMO's ``angle`` (degrees, 0 = north, clockwise) to radians (0 = +x, counter-clockwise)."""
    return np.radians(90.0 - np.asarray(angle_deg, dtype=float))


def _lane_polygons(shape: np.ndarray, width: float) -> list[np.ndarray]:
    """One quad per segment of a polyline of the given width (world coordinates)."""
    quads = []
    half = 0.5 * width
    for p, q in zip(shape[:-1], shape[1:], strict=True):
        d = q - p
        norm = math.hypot(d[0], d[1])
        if norm < 1e-9:
            continue
        n = np.array([-d[1], d[0]]) / norm * half
        quads.append(np.array([p + n, q + n, q - n, p - n]))
    return quads


def _offset_polyline(shape: np.ndarray, offset: float) -> np.ndarray:
    """Polyline shifted ``offset`` metres to its left (per-vertex averaged normals)."""
    d = np.diff(shape, axis=0)
    lengths = np.hypot(d[:, 0], d[:, 1])
    keep = lengths > 1e-9
    if not keep.any():
        return shape.copy()
    normals = np.stack([-d[:, 1], d[:, 0]], axis=1)
    normals[keep] /= lengths[keep, None]
    normals[~keep] = 0.0
    vn = np.zeros_like(shape)
    vn[:-1] += normals
    vn[1:] += normals
    vn /= np.maximum(np.hypot(vn[:, 0], vn[:, 1]), 1e-9)[:, None]
    return shape + offset * vn


def _dashes(line: np.ndarray, dash: float, gap: float) -> list[np.ndarray]:
    """Dash segments ``dash`` long every ``dash + gap`` metres along a polyline."""
    seg = np.hypot(*np.diff(line, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    out = []
    start = 0.5 * gap
    while start < total:
        stop = min(start + dash, total)
        s = np.linspace(start, stop, 4)
        out.append(np.stack([np.interp(s, cum, line[:, 0]), np.interp(s, cum, line[:, 1])], axis=1))
        start += dash + gap
    return out


def _road_lanes(net: Any) -> tuple[list[tuple[np.ndarray, float]], list[np.ndarray]]:
    """The drawn lanes of a sumolib net, as ``(shape (k,2), width)``, and the separators
    between them (left boundaries of all but the leftmost lane of each edge); internal
    edges and lanes with fewer than two shape points are left out."""
    lanes_out: list[tuple[np.ndarray, float]] = []
    separators: list[np.ndarray] = []
    for edge in net.getEdges():
        if edge.getFunction() == "internal":
            continue
        lanes = sorted(edge.getLanes(), key=lambda lane: lane.getIndex())
        for i, lane in enumerate(lanes):
            shape = np.asarray(lane.getShape(), dtype=float)
            if len(shape) < 2:
                continue
            lanes_out.append((shape, float(lane.getWidth())))
            if i < len(lanes) - 1:
                separators.append(_offset_polyline(shape, 0.5 * float(lane.getWidth())))
    return lanes_out, separators


def _junction_shapes(net: Any) -> list[np.ndarray]:
    """The polygons (at least three points) of a sumolib net's junctions."""
    return [np.asarray(node.getShape(), dtype=float) for node in net.getNodes() if len(node.getShape()) >= 3]


class TopDownRenderer:
    """Render top-down RGB frames of one SUMO net.

    Args:
        net_file: a ``.net.xml`` (read once with sumolib).
        width, height: frame size in pixels (fixed for the renderer's life).
        view: ``(xmin, ymin, xmax, ymax)`` in metres; default the whole net plus ``margin``.
            Expanded to the frame's aspect ratio (see the module doc).
        margin: metres added around the default view.
        lane_markings: draw white dashed separators between the lanes of an edge.
        min_vehicle_px: smallest drawn vehicle length and width, in pixels.
    """

    def __init__(
        self,
        net_file: str | Path,
        width: int = 800,
        height: int = 200,
        view: Sequence[float] | None = None,
        *,
        margin: float = 5.0,
        lane_markings: bool = True,
        min_vehicle_px: float = 2.0,
    ) -> None:
        import sumolib

        if width <= 0 or height <= 0:
            raise ValueError(f"frame size must be positive, got {width} x {height}")
        self.width = int(width)
        self.height = int(height)
        self.lane_markings = lane_markings
        self.min_vehicle_px = float(min_vehicle_px)
        self.net_file = Path(net_file)
        net = sumolib.net.readNet(str(self.net_file))

        self._lanes, self._separators = _road_lanes(net)
        self._junctions = _junction_shapes(net)
        self._lane_quads = [q for shape, w in self._lanes for q in _lane_polygons(shape, w)]

        pts = self._lane_quads + self._junctions
        if not pts:
            raise ValueError(f"{self.net_file}: the net has no lanes to draw")
        allpts = np.concatenate(pts)
        lo, hi = allpts.min(axis=0), allpts.max(axis=0)
        self.net_bounds: View = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
        if view is None:
            view = (lo[0] - margin, lo[1] - margin, hi[0] + margin, hi[1] + margin)
        self.set_view(view)

    # -- geometry -----------------------------------------------------------------------

    def set_view(self, view: Sequence[float]) -> None:
        """Change the shown area (metres) and redraw the static road (a few ms)."""
        xmin, ymin, xmax, ymax = (float(v) for v in view)
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(f"view must be (xmin, ymin, xmax, ymax) with max > min, got {tuple(view)}")
        scale = min(self.width / (xmax - xmin), self.height / (ymax - ymin))
        cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
        hw, hh = 0.5 * self.width / scale, 0.5 * self.height / scale
        self.scale = scale  # pixels per metre
        self.view: View = (cx - hw, cy - hh, cx + hw, cy + hh)
        self._static = self._draw_static()
        self._static_array = np.asarray(self._static)

    def follow(self, center_x: float, span: float, y_range: tuple[float, float], snap: float = 40.0) -> None:
        """Show ``span`` metres around ``center_x`` (snapped to ``snap`` m so that the road is
        redrawn only when the camera moves on; drawn roads are cached per position)."""
        cx = round(center_x / snap) * snap
        key = (cx, span, y_range)
        cache = self.__dict__.setdefault("_follow_cache", {})
        if key not in cache:
            self.set_view((cx - span / 2, y_range[0], cx + span / 2, y_range[1]))
            cache[key] = (self.scale, self.view, self._static, self._static_array)
        self.scale, self.view, self._static, self._static_array = cache[key]

    def lanes_y_range(self, x0: float, x1: float) -> tuple[float, float]:
        """The lowest and highest y (m) of the lanes that reach into ``x0 <= x <= x1``."""
        ys = [q[:, 1] for q in self._lane_quads if q[:, 0].max() >= x0 and q[:, 0].min() <= x1]
        if not ys:
            return self.net_bounds[1], self.net_bounds[3]
        y = np.concatenate(ys)
        return float(y.min()), float(y.max())

    def world_to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """Metres ``(..., 2)`` to pixel coordinates ``(..., 2)`` as (column, row), floats.

        Pixel ``(c, r)`` of the frame covers ``[c, c+1) x [r, r+1)``; rows grow downwards.
        """
        xy = np.asarray(xy, dtype=float)
        out = np.empty_like(xy)
        out[..., 0] = (xy[..., 0] - self.view[0]) * self.scale
        out[..., 1] = (self.view[3] - xy[..., 1]) * self.scale
        return out

    def _poly(self, pts: np.ndarray) -> list[tuple[float, float]]:
        return [tuple(p) for p in self.world_to_pixel(pts).tolist()]

    def _draw_static(self) -> Image.Image:
        img = Image.new("RGB", (self.width, self.height), BACKGROUND_GREEN)
        draw = ImageDraw.Draw(img)
        for junction in self._junctions:
            draw.polygon(self._poly(junction), fill=ASPHALT_GREY)
        for quad in self._lane_quads:
            draw.polygon(self._poly(quad), fill=ASPHALT_GREY)
        # Round the kinks of bent lanes so no wedge of background shows at a vertex.
        for shape, w in self._lanes:
            r = 0.5 * w * self.scale
            for c, row in self.world_to_pixel(shape[1:-1]).tolist():
                draw.ellipse((c - r, row - r, c + r, row + r), fill=ASPHALT_GREY)
        if self.lane_markings:
            line_px = max(1, round(0.15 * self.scale))
            for sep in self._separators:
                for dash in _dashes(sep, dash=3.0, gap=9.0):
                    draw.line(self._poly(dash), fill=MARKING_WHITE, width=line_px)
        return img

    # -- frames -------------------------------------------------------------------------

    def background(self) -> np.ndarray:
        """The static road as a fresh ``(height, width, 3)`` uint8 array."""
        return np.array(self._static_array)

    def vehicle_corners(
        self, xy: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray | float = 1.8
    ) -> np.ndarray:
        """Pixel corners ``(n, 4, 2)`` of the vehicles' rectangles (front-left, front-right, rear-right, rear-left)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        n = len(xy)
        heading = np.broadcast_to(np.asarray(heading, dtype=float), (n,))
        length = np.broadcast_to(np.asarray(length, dtype=float), (n,))
        width = np.broadcast_to(np.asarray(width, dtype=float), (n,))
        front = self.world_to_pixel(xy)
        # Pixel rows grow downwards: the heading's y component flips.
        u = np.stack([np.cos(heading), -np.sin(heading)], axis=1)  # forward, pixels
        v = np.stack([u[:, 1], -u[:, 0]], axis=1)  # to the vehicle's left, pixels
        lpx = length * self.scale
        wpx = width * self.scale
        center = front - 0.5 * lpx[:, None] * u
        hl = 0.5 * np.maximum(lpx, self.min_vehicle_px)[:, None]
        hw = 0.5 * np.maximum(wpx, self.min_vehicle_px)[:, None]
        return np.stack(
            [center + hl * u + hw * v, center + hl * u - hw * v, center - hl * u - hw * v, center - hl * u + hw * v],
            axis=1,
        )

    def render(
        self,
        xy: np.ndarray,
        heading: np.ndarray,
        length: np.ndarray,
        width: np.ndarray | float = 1.8,
        colors: np.ndarray | Sequence[int] | None = None,
    ) -> np.ndarray:
        """One frame with the given vehicles.

        Args:
            xy: ``(n, 2)`` front-bumper positions in metres.
            heading: ``(n,)`` radians, 0 = +x, counter-clockwise.
            length: ``(n,)`` (or scalar) metres; the rectangle extends backwards from the front bumper.
            width: ``(n,)`` or scalar metres.
            colors: ``(n, 3)`` uint8, or one RGB triple for all; default :data:`AV_GREEN`.

        Returns:
            ``(height, width, 3)`` uint8, a new array. Vehicles with a non-finite
            position, heading or size are skipped; those outside the view are clipped.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        n = len(xy)
        img = self._static.copy()
        if n:
            if colors is None:
                colors = AV_GREEN
            cols = np.broadcast_to(np.asarray(colors, dtype=np.uint8).reshape(-1, 3), (n, 3))
            corners = self.vehicle_corners(xy, heading, length, width)
            ok = np.isfinite(corners).all(axis=(1, 2))
            draw = ImageDraw.Draw(img)
            for quad, col in zip(corners[ok].tolist(), cols[ok].tolist(), strict=True):
                draw.polygon([tuple(p) for p in quad], fill=tuple(col))
        return np.array(img)


def annotate(
    frame: np.ndarray,
    renderer: TopDownRenderer,
    *,
    title: str,
    time_s: float,
    labels: Sequence[tuple[tuple[float, float], str]] = (),
) -> np.ndarray:
    """The frame with a legend band on top (colours, ``title``, the sim time) and a short
    text above each ``(xy, text)`` position (e.g. an AV's speed) that is in view. A new array."""
    from PIL import ImageFont

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default()
    draw.rectangle((0, 0, img.width, LEGEND_PX), fill=(25, 25, 25))
    x = 6
    for name, color in LEGEND:
        draw.rectangle((x, 6, x + 10, 16), fill=color)
        draw.text((x + 14, 5), name, fill=LABEL_WHITE, font=font)
        x += 14 + int(draw.textlength(name, font=font)) + 14
    clock = f"{title}   t = {time_s:5.1f} s"
    draw.text((img.width - int(draw.textlength(clock, font=font)) - 6, 5), clock, fill=LABEL_WHITE, font=font)
    if labels:
        px = renderer.world_to_pixel(np.array([xy for xy, _ in labels], dtype=float).reshape(-1, 2))
        for (c, r), (_, text) in zip(px.tolist(), labels, strict=True):
            w = draw.textlength(text, font=font)
            if LEGEND_PX + 12 <= r < img.height and 0 <= c - w / 2 and c + w / 2 < img.width:
                draw.text((c - w / 2, r - 16), text, fill=LABEL_WHITE, font=font)
    return np.asarray(img).copy()
