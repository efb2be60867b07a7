"""Plan positions of points given in a route's local frame (the FE region's): each on the
physical rail of its rail part (pipeline.track.figures.plan_lateral_m), against the
closed forms of the default turnout's geometry: a right-hand turnout whose diverging
route is a tangential arc of centre-line radius R from the toe at x = 0 (centre
(0, -R)), the through route straight along y = 0; rail centre lines o = G/2 + 36 mm
from the route's centre line (pipeline.track.figures.rail_lines)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.config import load_config
from pipeline.track import build_turnout
from pipeline.track.figures import part_rail_line, plan_lateral_m
from pipeline.track.turnout import RAIL_HEAD_HALF_WIDTH_M


@pytest.fixture(scope="module")
def layout():
    return build_turnout(load_config())


def _circle(R, x):
    return -160.0 + np.sqrt(R ** 2 - x ** 2)


# rail part -> closed form of its physical rail's plan centre line y(x) (R 160 m)
@pytest.mark.parametrize("route, rail, label, line", [
    ("diverging", 0, "switch", lambda x, o: _circle(160.0 + o, x)),    # curved switch rail (closed, left)
    ("diverging", 0, "stock", lambda x, o: np.full_like(x, o)),        # its stock rail: the through route's left
    ("diverging", 1, "stock", lambda x, o: _circle(160.0 - o, x)),     # open side: the diverging route's right
    ("through", 1, "switch", lambda x, o: np.full_like(x, -o)),        # straight switch rail (closed, right)
    ("through", 1, "stock", lambda x, o: _circle(160.0 - o, x)),       # its stock rail: the diverging route's right
    ("through", 0, "stock", lambda x, o: np.full_like(x, o)),          # open side
])
def test_points_sit_on_their_physical_rail(layout, route, rail, label, line):
    """A point at its part's centre (any local centre value, e.g. the FE's stock rail
    against the planed face) lies on the closed form's rail line within 0.1 mm (route
    sampling 0.1 m: chord error ~ 0.1^2 / (8 R) = 8 um, plus the normal offset's
    interpolation), 0.5-8 m past the toe; an offset from the centre is kept exactly
    (1e-12)."""
    assert layout.hand == "right" and layout.switch_radius_m == pytest.approx(160.0)
    o = layout.gauge_m / 2 + RAIL_HEAD_HALF_WIDTH_M
    x = np.linspace(0.5, 8.0, 31)
    centre = (0.7535 if rail == 0 else -0.7535) + 0.05 * np.sin(x)   # any local centre line
    y = plan_lateral_m(layout, route, x, centre, rail, label, centre)
    np.testing.assert_allclose(y, line(x, o), atol=1e-4)
    d = np.array([0.06, -0.03, 0.0])
    y2 = plan_lateral_m(layout, route, x[:3], centre[:3] + d, rail, label, centre[:3])
    np.testing.assert_allclose(y2 - y[:3], d, atol=1e-12)
    lx, ly = part_rail_line(layout, route, rail, label)
    np.testing.assert_allclose(np.interp(x, lx, ly), y, atol=1e-12)


def test_without_a_part_centre_the_route_centre_line_is_the_origin(layout):
    """NaN centre: the route's centre line at x plus the local y (diverging centre line
    -R + sqrt(R^2 - x^2), 0.1 mm)."""
    x = np.array([1.0, 4.0, 7.0])
    y = plan_lateral_m(layout, "diverging", x, 0.75, 0, "stock", np.nan)
    np.testing.assert_allclose(y, _circle(160.0, x) + 0.75, atol=1e-4)


def test_bad_route_or_rail_is_named(layout):
    with pytest.raises(ValueError, match="route"):
        plan_lateral_m(layout, "siding", [1.0], [0.7], 0, "stock", [0.7])
    with pytest.raises(ValueError, match="rail"):
        part_rail_line(layout, "through", 2, "stock")
