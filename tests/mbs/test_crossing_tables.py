"""The crossing in the MBS contact tables (pipeline.mbs.wheel_rail.build_contact_tables).

References: the plain table (the closure's stations are plain rails: equal lookups), the
crossing stations' own table (pipeline.contact.crossing; equal lookups at its stations),
the layout's zones, and the rule that each route's closed switch rail leads to its
crossing rail (the crossing lies on the switch side of the table).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.config.loader import load_config
from pipeline.contact.profiles import s1002
from pipeline.mbs.wheel_rail import WheelRailContact, build_contact_tables
from pipeline.track.crossing import NOSE, WING
from pipeline.track.turnout import build_turnout

N_Y = 61


@pytest.fixture(scope="module", params=["through", "diverging"])
def tables(request):
    cfg = load_config()
    layout = build_turnout(cfg)
    with np.errstate(invalid="ignore"):
        tb = build_contact_tables(s1002(), layout, request.param, n_y=N_Y, station_step_m=14.0)
    return request.param, layout, tb


def test_variable_range_covers_switch_and_crossing(tables):
    """The variable table runs from the toe to the last crossing station, the crossing
    stations lie in the crossing zone around the TNP (route s of the layout's nose)."""
    route, layout, tb = tables
    r = layout.routes[layout.routes.route == route]
    s_tnp = float(np.interp(layout.crossing_nose_x_m, r.x_m, r.s_m))
    assert tb.crossing_tnp_s_m == pytest.approx(s_tnp, abs=1e-12)
    assert tb.switch_s_range_m[0] == 0.0
    assert tb.switch_s_range_m[1] == pytest.approx(tb.crossing_s_range_m[1], abs=1e-12)
    assert set(tb.zone(np.array(tb.crossing_s_range_m))) == {"crossing"}
    g = layout.crossing
    assert tb.crossing_s_range_m[0] == pytest.approx(s_tnp + g.stations_s_m[0], abs=1e-12)


def test_closure_is_the_plain_table(tables):
    """Reference: the plain table. Mid-closure lookups of the variable table equal the
    plain table's (same geometry, part 0), to 1e-12."""
    route, layout, tb = tables
    s_mid = 0.5 * (14.0 + tb.crossing_s_range_m[0])
    y = np.linspace(-0.008, 0.008, 9)
    a = tb.switch.lookup(y, np.full(y.size, s_mid))
    b = tb.plain.lookup(y)
    assert np.array_equal(a["part"], b["part"])
    for k in ("gap_m", "y_rail_m", "contact_angle_rad", "hertz_C_N_per_m1p5"):
        assert np.allclose(np.nan_to_num(a[k]), np.nan_to_num(b[k]), rtol=0, atol=1e-12), k


def test_centred_wheel_on_wing_then_nose_on_the_switch_side(tables):
    """The centred wheelset's lowest contact on table side 0 (the switch side, which
    carries the crossing) is on the wing rail at the TNP and on the nose past the nose's
    full height; side 1 stays on its running rail (part 0)."""
    route, layout, tb = tables
    g = layout.crossing
    s0 = tb.crossing_tnp_s_m
    ta = np.tan(g.angle_rad)
    s_full = load_config().turnout.crossing.nose_full_height_width_m / ta
    for s_loc, want in ((0.0, WING), (s_full + 0.02, NOSE)):
        L = tb.switch.lookup(np.zeros(1), np.full(1, s0 + s_loc))
        p, gap = L["part"][0, 0], L["gap_m"][0, 0]
        lowest = p[np.nanargmin(np.where(p >= 0, gap, np.nan))]
        assert lowest == want, (route, s_loc)
        p1 = L["part"][0, 1]
        assert set(p1[p1 >= 0]) == {0}


def test_law_sees_the_crossing_parts(tables):
    """The law's lookup (WheelRailContact) returns nose contacts at the crossing: the
    passage's ``rail_part`` column comes from it."""
    from pipeline.mbs.vehicle_model import WheelsetState
    from pipeline.mbs.wheel_rail import RouteFrame
    route, layout, tb = tables
    r = layout.routes[layout.routes.route == route]
    s0 = tb.crossing_tnp_s_m + 0.5
    frame = RouteFrame.from_plan(r.s_m.to_numpy(), r.x_m.to_numpy(), r.y_m.to_numpy(),
                                 r.heading_rad.to_numpy(), 1, s0)
    law = WheelRailContact(tb, frame)
    # 0.2 mm below the rigid contact height at that station
    z = float(tb.switch.lookup(np.zeros(1), np.full(1, s0))["axle_z_m"][0]) - tb.z_datum_m - 2e-4
    st = WheelsetState(time_s=0.0, position_m=np.array([[0.0, 0.0, z]]), rotation=np.eye(3)[None],
                       velocity_mps=np.array([[10.0, 0.0, 0.0]]),
                       angular_velocity_rad_per_s=np.array([[0.0, -10.0 / 0.46, 0.0]]))
    *_, info = law.evaluate(st, details=True)
    turnout_wheel = 0 if tb.switch_side == 1 else 1
    on = info["active"][0, turnout_wheel]
    assert on.any() and set(info["part"][0, turnout_wheel][on]) == {NOSE}


def test_without_a_crossing_the_tables_are_unchanged():
    """A layout without crossing geometry keeps the plain closure and crossing."""
    cfg = load_config()
    layout = dataclasses.replace(build_turnout(cfg), crossing=None)
    tb = build_contact_tables(s1002(), layout, "through", n_y=N_Y, station_step_m=14.0)
    assert tb.switch_s_range_m == (0.0, 14.0) and np.isnan(tb.crossing_tnp_s_m)
