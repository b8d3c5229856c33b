"""Top-down frames of the committed ramp net (Pillow, no sumo-gui, no libsumo)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ttc_sumo.viz.render import (
    ASPHALT_GREY,
    AV_GREEN,
    BACKGROUND_GREEN,
    ENV_BLUE,
    OBSTACLE_RED,
    SCS_ORANGE,
    TopDownRenderer,
    sumo_angle_to_heading,
)

NET = Path(__file__).resolve().parents[2] / "sumo_nets" / "ramp_merge" / "ramp_merge.net.xml"
ZOOM = (150.0, -20.0, 250.0, 5.0)  # 100 m of upstream road, 8 px/m in 800 x 200


@pytest.fixture(scope="module")
def full() -> TopDownRenderer:
    return TopDownRenderer(NET)


@pytest.fixture(scope="module")
def zoom() -> TopDownRenderer:
    return TopDownRenderer(NET, view=ZOOM)


def _px(r: TopDownRenderer, frame: np.ndarray, x: float, y: float) -> tuple[int, ...]:
    c, row = r.world_to_pixel(np.array([x, y]))
    return tuple(int(v) for v in frame[int(row), int(c)])


def test_frame_shape_and_dtype(full):
    frame = full.render(np.empty((0, 2)), np.empty(0), np.empty(0))
    assert frame.shape == (200, 800, 3) and frame.dtype == np.uint8
    small = TopDownRenderer(NET, width=320, height=120)
    assert small.render(np.array([[100.0, -1.6]]), np.zeros(1), np.full(1, 5.0)).shape == (120, 320, 3)


def test_colour_constants():
    assert AV_GREEN == (0, 200, 0) and ENV_BLUE == (30, 90, 255)
    assert OBSTACLE_RED == (200, 0, 0) and SCS_ORANGE == (255, 140, 0)


def test_road_differs_from_background(full, zoom):
    for r in (full, zoom):
        bg = r.background()
        assert _px(r, bg, 150.0, -1.6) == ASPHALT_GREY  # lane centre of upstream
        assert _px(r, bg, 200.0, 4.0) == BACKGROUND_GREEN  # beside the road
        road = (bg != np.array(BACKGROUND_GREEN, dtype=np.uint8)).any(axis=2)
        assert 0 < road.mean() < 0.9
    # the ramp is drawn too
    assert _px(full, full.background(), 150.0, -31.66 + (150 - 101.65) * (23.66 / 168.35)) == ASPHALT_GREY
    # dashed separators: some white between the two upstream lanes in the zoomed view
    row = int(zoom.world_to_pixel(np.array([0.0, -3.2]))[1])
    assert (zoom.background()[row - 1 : row + 2] > 200).all(axis=2).any()


def test_vehicle_drawn_at_its_position(full, zoom):
    for r in (full, zoom):
        empty = r.background()
        frame = r.render(np.array([[200.0, -1.6]]), np.zeros(1), np.full(1, 5.0), 1.8, np.array([AV_GREEN], np.uint8))
        assert _px(r, empty, 197.5, -1.6) != AV_GREEN
        assert _px(r, frame, 197.5, -1.6) == AV_GREEN
        assert (frame == np.array(AV_GREEN, np.uint8)).all(axis=2).sum() >= 4
        # the rest of the frame is the static road
        changed = (frame != empty).any(axis=2)
        assert changed.sum() <= max(30, 2 * 5.0 * 1.8 * r.scale**2)


def test_rectangle_extends_back_from_front_bumper(zoom):
    one = np.array([[200.0, -4.8]])
    ahead = zoom.render(one, np.zeros(1), np.full(1, 5.0))
    assert _px(zoom, ahead, 198.0, -4.8) == AV_GREEN  # behind the bumper: the car
    assert _px(zoom, ahead, 202.0, -4.8) != AV_GREEN  # in front of it: road
    back = zoom.render(one, np.full(1, np.pi), np.full(1, 5.0))  # facing -x
    assert _px(zoom, back, 202.0, -4.8) == AV_GREEN and _px(zoom, back, 198.0, -4.8) != AV_GREEN
    up = zoom.render(one, np.full(1, np.pi / 2), np.full(1, 5.0))  # facing +y: body below
    assert _px(zoom, up, 200.0, -7.0) == AV_GREEN and _px(zoom, up, 200.0, -2.6) != AV_GREEN
    assert _px(zoom, up, 197.0, -4.8) != AV_GREEN  # 1.8 m wide, not 5 m
    np.testing.assert_allclose(sumo_angle_to_heading([90.0, 0.0, 180.0]), [0.0, np.pi / 2, -np.pi / 2])


def test_moving_the_vehicle_changes_the_frame(full, zoom):
    for r in (full, zoom):
        a = r.render(np.array([[200.0, -1.6]]), np.zeros(1), np.full(1, 5.0))
        b = r.render(np.array([[215.0, -1.6]]), np.zeros(1), np.full(1, 5.0))
        assert not np.array_equal(a, b)
        assert _px(r, b, 197.5, -1.6) == ASPHALT_GREY and _px(r, b, 212.5, -1.6) == AV_GREEN


def test_colours_widths_and_bad_rows(zoom):
    xy = np.array([[170.0, -1.6], [190.0, -4.8], [np.nan, 0.0], [230.0, -1.6]])
    cols = np.array([ENV_BLUE, OBSTACLE_RED, AV_GREEN, SCS_ORANGE], np.uint8)
    frame = zoom.render(xy, np.zeros(4), np.array([5.0, 12.0, 5.0, 5.0]), np.array([1.8, 2.5, 1.8, 1.8]), cols)
    assert _px(zoom, frame, 167.5, -1.6) == ENV_BLUE
    assert _px(zoom, frame, 181.0, -4.8) == OBSTACLE_RED  # 12 m truck
    assert _px(zoom, frame, 227.5, -1.6) == SCS_ORANGE
    assert not (frame == np.array(AV_GREEN, np.uint8)).all(axis=2).any()  # NaN row skipped
    # one colour for all, scalar length
    frame = zoom.render(xy[:2], np.zeros(2), 5.0, colors=ENV_BLUE)
    assert _px(zoom, frame, 187.5, -4.8) == ENV_BLUE


def test_view_fitting_keeps_everything_in_frame(full):
    w, h = full.width, full.height
    xmin, ymin, xmax, ymax = full.net_bounds
    corners = full.world_to_pixel(np.array([[xmin, ymin], [xmax, ymax], [xmin, ymax], [xmax, ymin]]))
    assert (corners >= 0).all() and (corners[:, 0] <= w).all() and (corners[:, 1] <= h).all()
    # the far ends of both ramps and of the main road are drawn
    bg = full.background()
    for x, y in [(102.0, -31.4), (998.0, -17.5), (1.0, -1.6), (1099.0, -4.8)]:
        assert _px(full, bg, x, y) == ASPHALT_GREY, (x, y)
        frame = full.render(np.array([[x + 2.5, y]]), np.zeros(1), np.full(1, 5.0))
        assert (frame == np.array(AV_GREEN, np.uint8)).all(axis=2).any(), (x, y)
    # a requested view of another aspect ratio is kept whole, with square pixels
    for view in [(0.0, -50.0, 100.0, 50.0), (0.0, -5.0, 2000.0, 0.0)]:
        r = TopDownRenderer(NET, view=view)
        req = r.world_to_pixel(np.array([[view[0], view[1]], [view[2], view[3]]]))
        assert (req >= -1e-6).all() and (req[:, 0] <= w + 1e-6).all() and (req[:, 1] <= h + 1e-6).all()
        ex = r.view
        assert (ex[2] - ex[0]) * r.scale == pytest.approx(w) and (ex[3] - ex[1]) * r.scale == pytest.approx(h)
    with pytest.raises(ValueError):
        TopDownRenderer(NET, view=(10.0, 0.0, 5.0, 1.0))
