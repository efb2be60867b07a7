"""Tests of the rigid wheelset contact geometry and contact tables.

References: symmetry of a centred wheelset; S1002 nominal rolling radius 0.46 m
at the tread datum (EN 13715); the nominal flangeway clearance from standard
dimensions, (1435 - 1360 - 2 x 32.5)/2 = 5 mm (gauge, flange-back distance and
S1002 flange thickness); the rail crown radius R300 of 60E1; an independent
parabola fit of the S1002 file points for the wheel's lateral radius.
"""

import numpy as np
import pytest

from pipeline.contact.geometry import wheelset_contact
from pipeline.contact.profiles import rail_profile, s1002
from pipeline.contact.tables import contact_table, switch_stations


@pytest.fixture(scope="module")
def table():
    # 0.05 mm lateral steps over +-12 mm
    return contact_table(s1002(), y_range_m=(-0.012, 0.012), n_y=481)


def test_centred_wheelset_symmetric_and_r0(table):
    """Centred: roll 0, mirrored contact points, equal rolling radii; the
    closest contact's rolling radius is 0.46 m within 0.5 mm (issue 3)."""
    i0 = 240
    assert table.y_m[i0] == 0.0
    v = {k: a[0, :, i0] for k, a in table.values.items()}
    assert abs(table.roll_rad[0, i0]) < 1e-12
    assert v["y_track_m"][0, 0] == pytest.approx(-v["y_track_m"][1, 0], abs=1e-12)
    assert v["rolling_radius_m"][0, 0] == pytest.approx(v["rolling_radius_m"][1, 0], abs=1e-12)
    assert v["rolling_radius_m"][0, 0] == pytest.approx(0.46, abs=0.5e-3)
    # the closest contact touches (gap 0 within 1e-8 m)
    assert np.all(np.abs(v["gap_m"][:, 0]) < 1e-8)


def test_antisymmetry_of_the_table(table):
    """Shift +y on the right equals shift -y on the left (mirror symmetry of the
    track): rolling radii and roll angles, within 1e-9 m / 1e-9 rad."""
    r = table.values["rolling_radius_m"][0, :, :, 0]
    assert np.allclose(r[0], r[1][::-1], atol=1e-9)
    assert np.allclose(table.roll_rad[0], -table.roll_rad[0][::-1], atol=1e-9)


def test_flange_contact_near_flangeway_clearance(table):
    """The closest contact moves onto the flange (wheel position beyond the flange
    root, y_wheel < -26 mm) within 0.5 mm of the nominal 5 mm flangeway
    clearance; by the horizontal flange-to-gauge-face distance at the gauge point
    depth (14 mm, computed from the placed profiles) the contact angle exceeds
    0.9 rad (flank contact)."""
    y = table.y_m
    yw = table.values["y_wheel_m"][0, 0, :, 0]
    on_flange = (y > 0) & (yw < -0.026)
    y_flange = y[np.argmax(on_flange)]
    assert y_flange == pytest.approx(0.005, abs=0.5e-3)
    from pipeline.contact.profiles import rail_offset_m, wheel_offset_m
    g, w = rail_profile(), s1002()
    jt, jf = np.argmax(g.z_m), np.argmin(w.z_m)
    z = g.z_m[jt] - 0.014
    face = (w.y_m > w.y_m[jf]) & (w.y_m < 0)
    d14 = (np.interp(z, g.z_m[: jt + 1], g.y_m[: jt + 1]) + rail_offset_m(g)
           - np.interp(-0.014, w.z_m[face], w.y_m[face]) - wheel_offset_m())
    ang = table.values["contact_angle_rad"][0, 0, :, 0]
    assert 0.006 < d14 < 0.0075
    assert np.all(ang[(y >= d14) & (y <= d14 + 0.5e-3)] > 0.9)


def test_contact_jumps_are_found(table):
    """Contact jumps are kept, not smoothed.

    (1) Tread -> flange root: over a range of y the right wheel has two separate
    contact points (tread and flange root, > 8 mm apart on the wheel), and inside
    it the closest contact jumps from one to the other between neighbouring
    table points (0.05 mm apart) by > 8 mm on the wheel, where a continuous
    contact moves at most a few tenths of a mm.
    (2) Onto the flange flank the rolling radius steps by > 5 mm between two
    table points; a continuous contact could change it by at most
    tan(75 deg) x 0.05 mm = 0.19 mm. The lookup keeps both jumps."""
    y = table.y_m
    yw = table.values["y_wheel_m"][0, 0]
    n = (table.part[0, 0] >= 0).sum(axis=-1)
    two = (n == 2) & (y > 0.003)
    assert two.sum() >= 5
    assert np.all(np.abs(yw[two, 0] - yw[two, 1]) > 8e-3)
    dyw = np.abs(np.diff(yw[:, 0]))
    k1 = np.nonzero(two[:-1] & two[1:] & (dyw > 8e-3))[0]
    assert k1.size == 1
    r = table.values["rolling_radius_m"][0, 0, :, 0]
    step = np.abs(np.diff(r))
    k2 = np.argmax(step)
    assert step[k2] > 5e-3 and 0.005 < y[k2] < 0.008
    # The lookup keeps both jumps: across the cell the contacts are never mixed into an
    # intermediate position (each is one of the table's own contacts, weighted), and the
    # closest contact (least gap among those present) jumps by the full amount.
    def dominant(res, field):
        gap = np.where(res["weight"][0, 0] > 0.5, res["gap_m"][0, 0], np.inf)
        return res[field][0, 0, np.argmin(gap)]

    for k, big in ((k1[0], 8e-3), (k2, None)):
        lo = table.lookup([y[k]])
        hi = table.lookup([y[k + 1]])
        mid = table.lookup([0.5 * (y[k] + y[k + 1])])
        ends = {round(float(v), 6) for v in (table.values["y_wheel_m"][0, 0, k, :].tolist()
                                              + table.values["y_wheel_m"][0, 0, k + 1, :].tolist())
                if np.isfinite(v)}
        on = mid["weight"][0, 0] > 0
        for v in mid["y_wheel_m"][0, 0][on]:
            assert min(abs(v - e) for e in ends) < 0.5e-3   # a table contact, not a mixture
        if big:
            assert abs(dominant(hi, "y_wheel_m") - dominant(lo, "y_wheel_m")) > big
        else:
            assert abs(dominant(hi, "rolling_radius_m") - dominant(lo, "rolling_radius_m")) > 5e-3
    # and interpolates linearly between compatible points
    mid = table.lookup([0.5 * (y[100] + y[101])])["rolling_radius_m"][0, 0, 0]
    assert mid == pytest.approx(0.5 * (r[100] + r[101]), abs=1e-12)


def test_curvatures_at_centred_contact(table):
    """Rail lateral radius on the crown = R300 (section geometry) within 0.5 %;
    wheel rolling-direction radius r/cos(delta_w) (Meusnier); wheel lateral
    radius vs a parabola fitted to the raw S1002 file points within 10 %."""
    v = {k: a[0, 0, 240, 0] for k, a in table.values.items()}
    assert v["ry_rail_m"] == pytest.approx(0.300, rel=0.005)
    assert np.isinf(v["rx_rail_m"])
    w = s1002()
    yw = v["y_wheel_m"]
    m = np.abs(w.y_m - yw) < 3e-3
    c2, c1, _ = np.polyfit(w.y_m[m] - yw, w.z_m[m], 2)
    assert v["ry_wheel_m"] == pytest.approx(1 / (2 * c2), rel=0.10)
    assert v["rx_wheel_m"] == pytest.approx(v["rolling_radius_m"] / np.cos(np.arctan(c1)), rel=1e-3)


def test_prescribed_roll_lifts_one_wheel():
    """A prescribed roll of 1 mrad (lifting the right wheel): the left wheel
    touches and the right wheel's gap is 2 e phi (e = 0.7532 m, half the
    contact spacing) within 5 % (the contact points also move slightly)."""
    c = wheelset_contact(s1002(), [0.0], roll_rad=1e-3, gap_tol_m=1e-2)
    assert c.gap_m[1, 0, 0] == pytest.approx(0.0, abs=1e-8)
    assert c.gap_m[0, 0, 0] == pytest.approx(2 * 0.7532 * 1e-3, rel=0.05)


def test_contact_moves_to_switch_rail_as_head_widens():
    """Switch stations (track-description numbers s, head width, height below
    stock): head widening 5 -> 70 mm, rising from 6 mm below the stock rail to
    level at 10.5 m. Centred wheelset, right wheel: the closest contact is on the
    stock rail (part 0) first and on the switch rail (part 1) last and stays
    there once transferred; before the transfer it moves towards the field on the
    stock rail as the widening switch rail pushes the stock rail out."""
    n = 12
    s = np.linspace(0.0, 14.0, n)
    width = np.linspace(0.005, 0.070, n)
    below = np.maximum(0.0, 0.006 * (1 - s / 10.5))
    t = contact_table(s1002(), y_range_m=(-0.004, 0.004), n_y=9,
                      stations=switch_stations(s, width, below))
    part0 = t.part[:, 0, 4, 0]  # station, right side, y = 0, closest contact
    assert part0[0] == 0 and part0[-1] == 1
    first = np.argmax(part0 == 1)
    assert np.all(part0[first:] == 1) and np.all(part0[:first] == 0)
    y_rail = t.values["y_rail_m"][:first, 0, 4, 0]
    assert np.all(np.diff(y_rail) > 0)
    out = t.lookup([0.0, 0.0], s_m=[s[0], s[-1]])
    assert out["part"][0, 0, 0] == 0 and out["part"][1, 0, 0] == 1


def test_bad_input():
    with pytest.raises(ValueError, match="y_m"):
        wheelset_contact(s1002(), [0.2])
    with pytest.raises(ValueError, match="wheel"):
        wheelset_contact(rail_profile(), [0.0])
    with pytest.raises(ValueError, match="n_y"):
        contact_table(s1002(), n_y=2)


def test_extra_fields_interpolate_like_the_geometry(table):
    """Reference: the table's own geometry interpolation. An extra field equal to a
    geometry field (rolling radius) and one affine in it (2 r + 1 m) are looked up
    at 200 random shifts: identical to the looked-up geometry (exact, 1e-15 m), so the
    extra fields share the weights and the contact-jump rule. Bad shapes and name
    clashes raise one-line ValueErrors."""
    r = table.values["rolling_radius_m"]
    t2 = table.with_extra(copy_r_m=r, affine_m=2 * r + 1.0)
    assert table.extra == {} and set(t2.extra) == {"copy_r_m", "affine_m"}
    y = np.random.default_rng(3).uniform(-0.012, 0.012, 200)
    out = t2.lookup(y)
    ref = out["rolling_radius_m"]
    ok = np.isfinite(ref)
    assert ok.sum() > 200
    assert np.allclose(out["copy_r_m"][ok], ref[ok], rtol=0, atol=1e-15)
    assert np.allclose(out["affine_m"][ok], 2 * ref[ok] + 1.0, rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="^extra:"):
        table.with_extra(bad=np.zeros(3))
    with pytest.raises(ValueError, match="^extra:"):
        table.with_extra(gap_m=r)


def test_lookup_keeps_flat_infinite_radii(table):
    """Reference: a straight rail has an infinite longitudinal radius (rx_rail = inf in
    every entry); between grid points the lookup must return inf, never NaN (inf - inf),
    for every active contact, while finite fields stay finite."""
    rx = table.values["rx_rail_m"]
    assert np.all(np.isinf(rx[table.part >= 0]))
    y = 0.5 * (table.y_m[:-1] + table.y_m[1:])            # every mid-point
    out = table.lookup(y)
    act = out["part"] >= 0
    assert act.any()
    assert np.all(np.isinf(out["rx_rail_m"][act]))
    assert not np.isnan(out["rx_rail_m"][act]).any()
    assert np.all(np.isfinite(out["rolling_radius_m"][act]))


def test_jump_hands_over_by_weights_linearly(table):
    """Reference: the lookup's regularisation contract (tables._blend). Where the contact
    jumps between neighbouring entries (flange flank: rolling radius steps > 5 mm), the
    old contact fades out with weight 1 − t and the new one fades in with weight t, each
    with its own geometry, so a normal force scaled by the weights is continuous in y."""
    y = table.y_m
    r = table.values["rolling_radius_m"][0, 0, :, 0]
    k = int(np.argmax(np.abs(np.diff(r))))
    for t in (0.1, 0.25, 0.5, 0.9):
        res = table.lookup([y[k] + t * (y[k + 1] - y[k])])
        w = res["weight"][0, 0]
        rr = res["rolling_radius_m"][0, 0]
        old = np.isclose(rr, r[k], atol=1e-9)
        new = np.isclose(rr, r[k + 1], atol=1e-9)
        assert w[old].sum() == pytest.approx(1 - t, abs=1e-9)
        assert w[new].sum() == pytest.approx(t, abs=1e-9)


def test_lookup_fast_path_equals_pairing(monkeypatch):
    """Reference: the pairing blend (tables._blend_paired), a second method. The lookup's
    fast path (slot-by-slot interpolation where the pairing is the identity) must give
    the same parts, values and weights to 1e-12 over a switch panel's table (stations
    with stock and switch rail, two-point contact, contact jumps) at random (y, s)."""
    from pipeline.config import load_config
    from pipeline.contact import tables
    from pipeline.mbs.wheel_rail import build_contact_tables
    from pipeline.track.turnout import build_turnout
    cfg = load_config()
    sw = build_contact_tables(s1002(), build_turnout(cfg), "diverging", n_y=81,
                              station_step_m=2.0).switch
    rng = np.random.default_rng(3)
    y = rng.uniform(sw.y_m[0], sw.y_m[-1], 4000)
    s = rng.uniform(sw.s_m[0], sw.s_m[-1], 4000)
    paired_rows = []
    orig = tables._blend_paired

    def counting(pa, *args):
        paired_rows.append(pa.shape[0])
        return orig(pa, *args)

    monkeypatch.setattr(tables, "_blend_paired", counting)
    fast = sw.lookup(y, s)
    monkeypatch.setattr(tables, "_blend", orig)
    slow = sw.lookup(y, s)
    assert set(fast) == set(slow)
    for k in fast:
        np.testing.assert_array_equal(np.isnan(fast[k]), np.isnan(slow[k]), err_msg=k)
        np.testing.assert_allclose(fast[k], slow[k], rtol=1e-12, atol=1e-15, err_msg=k)
    # both paths are exercised: some rows need the pairing, most do not (3 blends per row)
    assert 0 < sum(paired_rows[:3]) < 0.5 * 3 * y.size, paired_rows
