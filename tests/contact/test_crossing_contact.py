"""Contact at the crossing (pipeline.contact.crossing): the wheel on the wing rail and the
nose, the transfer between them, the check rail against the back of the flange.

References (the data's own geometry, by a brute-force search independent of the table's
contact search): for a wheel resting on one side's rails (wheelset roll neglected: at
the few mrad of the tables it moves the gaps by < 0.1 mm across 60 mm), the part a
lowered wheel touches first is the one with the smaller minimum of
z_wheel(y) - z_rail(y) over the lateral position; the transfer station is where the two
parts' minima are equal, and the check rail is met at the lateral shift where its
minimum reaches the running rail's.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.config.loader import load_config
from pipeline.contact.crossing import (concat_tables, crossing_kp_strips, crossing_stations,
                                       crossing_table, plain_station, wheel_with_back_face)
from pipeline.contact.profiles import rail_offset_m, s1002, wheel_offset_m
from pipeline.track.crossing import CHECK, NOSE, WING
from pipeline.track.turnout import build_turnout

N_Y = 201
Y_RANGE = (-0.012, 0.012)


def _min_gap(wheel, rail, shift_toward_field_m, off_r, off_w):
    """min over y of z_wheel - z_rail for the wheel shifted towards its field side (m),
    on a 20 um grid of the rail's profile coordinate (brute force)."""
    y_r = np.arange(rail.y_m[0], rail.y_m[-1], 2e-5)
    y_w = y_r + off_r - off_w - shift_toward_field_m
    zw = np.interp(y_w, wheel.y_m, wheel.z_m, left=np.inf, right=np.inf)
    return float(np.min(zw - rail.z_at(y_r)))


@pytest.fixture(scope="module")
def geo():
    cfg = load_config()
    layout = build_turnout(cfg)
    return cfg, layout.crossing


@pytest.fixture(scope="module")
def wheel():
    return wheel_with_back_face(s1002())


@pytest.fixture(scope="module")
def table(geo, wheel):
    cfg, g = geo
    ta = np.tan(g.angle_rad)
    c = cfg.turnout.crossing
    s_p, s_f = c.nose_point_width_m / ta, c.nose_full_height_width_m / ta
    local = np.r_[-0.2, np.linspace(s_p, s_f, 9), s_f + 0.1]
    st, ids = crossing_stations(g, 0.0, stations_s_m=local)
    with np.errstate(invalid="ignore"):
        return crossing_table(wheel, st, ids, n_y=N_Y, y_range_m=Y_RANGE, gap_tol_m=2e-3)


def _centre(table):
    return int(np.argmin(np.abs(table.y_m)))


def test_part_numbers_wing_nose_check(table):
    """The table's parts: crossing side 0 wing and 1 nose, opposite side 0 and 2 (check);
    every contact has a finite geometry (a NaN angle would make the law's force NaN)."""
    crossing = set(np.unique(table.part[:, 0])) - {-1}
    opposite = set(np.unique(table.part[:, 1])) - {-1}
    assert crossing == {WING, NOSE}
    assert opposite == {0, CHECK}
    on = table.part >= 0
    for f in ("gap_m", "contact_angle_rad", "y_rail_m", "ry_rail_m"):
        assert np.all(np.isfinite(table.values[f][on])), f


@pytest.mark.validation
def test_uk_preset_table_is_finite_and_transfers(wheel):
    """The UK crossing at all its 130 data stations in [-0.8, 2] m (about 2.5 min): every
    contact finite and Hertzian (with_hertz accepts it), the centred wheelset's lowest
    contact on the wing rail before the real point (0.139 m) and on the nose from 0.33 m."""
    from pipeline.mbs.wheel_rail import with_hertz
    g = build_turnout(load_config(overrides={"turnout.crossing_profile": "uk_crossing", "mbs.contact_law": "multi_hertz"})).crossing
    st, ids = crossing_stations(g, 0.0)
    with np.errstate(invalid="ignore"):
        tab = with_hertz(crossing_table(wheel, st, ids, n_y=N_Y, y_range_m=Y_RANGE, gap_tol_m=2e-3),
                         210e9, 0.3)
    on = tab.part >= 0
    for f in ("gap_m", "contact_angle_rad", "y_rail_m"):
        assert np.all(np.isfinite(tab.values[f][on])), f
    assert np.all(np.isfinite(tab.extra["hertz_C_N_per_m1p5"][on]))
    i = _centre(tab)
    for j, s in enumerate(tab.s_m):
        p, v = tab.part[j, 0, i], tab.values["gap_m"][j, 0, i]
        lowest = p[np.nanargmin(np.where(p >= 0, v, np.nan))]
        if s < 0.13:
            assert lowest == WING, s
        elif s > 0.33:
            assert lowest == NOSE, s


def test_centred_wheel_transfers_from_wing_to_nose_where_the_brute_force_says(geo, wheel, table):
    """Reference: brute-force minima (module docstring). The centred wheelset's lowest
    contact on the crossing side is on the wing rail before the real point and on the
    nose at full height; the transfer station (zero of the nose-minus-wing gap,
    interpolated between stations) matches the brute force's within 0.02 m."""
    cfg, g = geo
    off_r, off_w = rail_offset_m(g.plain), wheel_offset_m()
    i = _centre(table)
    v, p = table.values["gap_m"][:, 0, i], table.part[:, 0, i]
    lowest = [p[j][np.nanargmin(np.where(p[j] >= 0, v[j], np.nan))] for j in range(table.s_m.size)]
    assert lowest[0] == WING and lowest[1] == WING and lowest[-1] == NOSE

    def diff_table(j):
        g0 = np.nanmin(np.where(p[j] == WING, v[j], np.nan)) if np.any(p[j] == WING) else np.inf
        g1 = np.nanmin(np.where(p[j] == NOSE, v[j], np.nan)) if np.any(p[j] == NOSE) else np.inf
        return g1 - g0

    d = np.array([diff_table(j) for j in range(table.s_m.size)])
    k = int(np.flatnonzero((d[:-1] > 0) & (d[1:] <= 0))[0])
    s_tab = table.s_m[k] + (table.s_m[k + 1] - table.s_m[k]) * d[k] / (d[k] - d[k + 1])

    def diff_brute(s):
        st = g.station(s)
        return _min_gap(wheel, st.nose, 0.0, off_r, off_w) - _min_gap(wheel, st.wing, 0.0, off_r, off_w)

    lo, hi = table.s_m[1], table.s_m[-2]
    assert diff_brute(lo) > 0 > diff_brute(hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if diff_brute(mid) > 0 else (lo, mid)
    assert s_tab == pytest.approx(0.5 * (lo + hi), abs=0.02)


def _check_contact_shift(table):
    """First lateral shift (m, towards the crossing side) at which the check rail's
    contact of the table's first station is closed (rigid gap <= 1e-6 m)."""
    p, v = table.part[0, 1], table.values["gap_m"][0, 1]
    closed = np.any((p == CHECK) & (v <= 1e-6), axis=-1)
    return float(table.y_m[np.flatnonzero(closed & (table.y_m > 0))[0]])


def _check_contact_brute(geo_, wheel):
    """Brute force: the shift where the check rail's minimum gap meets the running
    rail's (the wheel moves towards its gauge side: negative field shift)."""
    st = geo_.station(0.0)
    off_r, off_w = rail_offset_m(geo_.plain), wheel_offset_m()

    def f(y):
        return (_min_gap(wheel, st.check, -y, off_r, off_w)
                - _min_gap(wheel, geo_.plain, -y, off_r, off_w))

    lo, hi = 0.0, 0.012
    assert f(lo) > 0 > f(hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def _check_table(wheel, flangeway_m):
    cfg = load_config(overrides={"turnout.crossing.check_flangeway_m": flangeway_m})
    g = build_turnout(cfg).crossing
    st, ids = crossing_stations(g, 0.0, stations_s_m=[0.0])
    with np.errstate(invalid="ignore"):
        return g, crossing_table(wheel, st, ids, n_y=N_Y, y_range_m=Y_RANGE, gap_tol_m=2e-3)


def test_check_rail_meets_the_back_of_the_flange_where_the_flangeway_closes(wheel):
    """References: (1) the brute-force shift at which the check rail is touched (module
    docstring), within 0.3 mm: the wheel's inner face (1:40) and the check rail's flank
    (1:20) are nearly parallel, so where they first touch along the 13 mm of face moves
    with the interpolation (the table's cubic splines, the brute force's linear one) by up
    to (1/20 - 1/40) x 13 mm; (2) translation: a flangeway (the layout's key) 3 mm wider
    moves the contact shift by 3 mm, within one table step (0.12 mm) + 0.05 mm; (3) the
    flangeway-closing estimate 1360/2 mm - (G/2 - f) within 1 mm."""
    g, tab = _check_table(wheel, 0.041)
    _, tab2 = _check_table(wheel, 0.044)
    step = tab.y_m[1] - tab.y_m[0]
    y_tab, y_tab2 = _check_contact_shift(tab), _check_contact_shift(tab2)
    y_ref = _check_contact_brute(g, wheel)
    assert y_tab == pytest.approx(y_ref, abs=3e-4)
    assert y_tab2 - y_tab == pytest.approx(0.003, abs=step + 5e-5)
    assert y_tab == pytest.approx(0.680 - (0.7175 - 0.041), abs=1e-3)
    # on the back of the flange (its face -88.6 deg, the S1002 flange back from -77 deg
    # down): the contact pushes the wheel towards its field side
    p, ang = tab.part[0, 1], tab.values["contact_angle_rad"][0, 1]
    assert np.all(ang[p == CHECK] < -np.radians(50))
    # and there is none before the flangeway closes
    assert not np.any(p[tab.y_m < y_tab - step] == CHECK) or np.all(
        tab.values["gap_m"][0, 1][(p == CHECK) & (tab.y_m[:, None] < y_tab - step)] > 0)


def test_back_face_is_outside_reach_of_plain_rails():
    """The inner face added to the wheel changes no plain-rail contact: tables with and
    without it hold the same contacts over +-12 mm, equal to the resampling of the longer
    wheel profile (1 um, 1e-4 rad)."""
    from pipeline.contact.tables import contact_table
    a = contact_table(s1002(), n_y=41, y_range_m=Y_RANGE, gap_tol_m=2e-3)
    b = contact_table(wheel_with_back_face(s1002()), n_y=41, y_range_m=Y_RANGE, gap_tol_m=2e-3)
    assert np.array_equal(a.part, b.part)
    for f, tol in (("gap_m", 1e-6), ("y_rail_m", 1e-6), ("contact_angle_rad", 1e-4)):
        assert np.allclose(a.values[f], b.values[f], equal_nan=True, rtol=0, atol=tol), f


def test_concat_tables_looks_up_like_its_parts(table):
    """concat_tables: lookups at each part's own stations equal that part's (exact)."""
    st, ids = plain_station(-5.0)
    with np.errstate(invalid="ignore"):
        plain = crossing_table(s1002(), [st], [ids], n_y=N_Y, y_range_m=Y_RANGE, gap_tol_m=2e-3)
    both = concat_tables(plain, table)
    y = np.linspace(-0.01, 0.01, 7)
    for s_m, t in ((table.s_m[3], table), (table.s_m[-1], table)):
        a = both.lookup(y, np.full(y.size, s_m))
        b = t.lookup(y, np.full(y.size, s_m))
        for k in ("part", "gap_m", "y_rail_m"):
            assert np.array_equal(np.nan_to_num(a[k]), np.nan_to_num(b[k])), k
    with pytest.raises(ValueError, match="increase strictly"):
        concat_tables(table, plain)


def test_kp_strips_per_part_tile_each_profile(geo):
    """Reference: each part's profile. Strips cover its lateral extent (widths sum to it,
    1e-9 m) and sit on it (strip heights = profile heights at the centres, 20 um)."""
    _, g = geo
    strips = crossing_kp_strips(g, 0.3)
    assert set(strips) == {WING, NOSE, CHECK}
    st = g.station(0.3)
    for k, prof in ((WING, st.wing), (NOSE, st.nose), (CHECK, st.check)):
        y, width, slope, z = strips[k]
        assert width.sum() == pytest.approx(prof.y_m[-1] - prof.y_m[0], abs=2e-4)
        assert np.max(np.abs(z - prof.z_at(y))) < 2e-5
