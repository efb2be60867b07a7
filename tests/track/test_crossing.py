"""The crossing geometry (pipeline.track.crossing).

References:
- parametric crossing against its closed form (module docstring): nose width at the
  gauge-point depth s tan(alpha), wing rail gauge face max(0, s tan(alpha) + f), real
  point w_p / tan(alpha), the nose drop; the default turnout's angle 1:7.43 from
  pipeline.track.turnout.crossing_geometry (sqrt(2 R G) nose, R = 160 m);
- the check rail's flangeway measured on the profiles equals the config's;
- the UK preset against the data's own geometry: the nose's diverging face, traced at
  10 mm depth in the raw slices, runs at 1:9.25 (its name's crossing ratio).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.config.loader import load_config
from pipeline.contact.profiles import gauge_point, uk_crossing
from pipeline.errors import ConfigError
from pipeline.track.crossing import parametric_slices, read_crossing_slices_csv, split_heads
from pipeline.track.turnout import build_turnout


def _face_at_depth(prof, depth_m, side):
    """Lateral position (m) of a profile's face ``depth_m`` below its top, on its gauge
    (-y, side -1) or field (+y, side +1) side: linear interpolation of the profile."""
    j = int(np.argmax(prof.z_m))
    target = prof.z_m[j] - depth_m
    if side < 0:
        y, z = prof.y_m[: j + 1], prof.z_m[: j + 1]
    else:
        y, z = prof.y_m[j:][::-1], prof.z_m[j:][::-1]
    k = np.nonzero(z <= target)[0][-1]
    t = (target - z[k]) / (z[k + 1] - z[k])
    return float(y[k] + t * (y[k + 1] - y[k]))


@pytest.fixture(scope="module")
def default_crossing():
    cfg = load_config()
    return cfg, build_turnout(cfg)


def test_default_crossing_angle_is_the_layouts(default_crossing):
    """Reference: the layout's crossing angle (1:7.43 for R 160 m, G 1.435 m), tol 1e-12."""
    cfg, layout = default_crossing
    geo = layout.crossing
    assert geo.source == "parametric"
    assert geo.angle_rad == pytest.approx(layout.crossing_angle_rad, abs=1e-12)
    assert 1 / np.tan(geo.angle_rad) == pytest.approx(7.433, abs=1e-3)


def test_parametric_nose_and_wing_follow_the_closed_form(default_crossing):
    """Reference: closed form of the module docstring; nose width measured as the
    distance between the nose's two faces at the 14 mm gauge depth minus the plain
    head's own (both faces are the plain head's gauge faces), tolerance 0.05 mm; wing
    rail gauge point at y_g + max(0, s tan a + f), 1e-9 m."""
    cfg, layout = default_crossing
    geo = layout.crossing
    c = cfg.turnout.crossing
    ta = np.tan(geo.angle_rad)
    y_g, _ = gauge_point(geo.plain)
    s_p = c.nose_point_width_m / ta
    assert geo.real_point_s_m == pytest.approx(s_p, abs=1e-9)
    top = geo.plain.z_m.max()
    for s in (0.15, 0.25, 0.35):
        st = geo.station(s)
        drop = float(np.interp(s, geo.slices.s_m, geo.slices.nose_drop_m))
        depth = 0.014 + drop + (st.nose.z_m.max() - top)    # the gauge depth, lowered
        # the nose's own gauge face stays on the route's gauge line
        assert _face_at_depth(st.nose, depth, -1) == pytest.approx(y_g, abs=1e-6)
        # its other face is the other route's gauge line, s tan(a) towards the field
        far = _face_at_depth(st.nose, depth, +1)
        assert far - y_g == pytest.approx(s * ta, abs=5e-5), s
        d_w = max(0.0, s * ta + c.flangeway_m)
        assert gauge_point(st.wing)[0] - y_g == pytest.approx(d_w, abs=1e-9)
        # flangeway between the nose's far face and the wing rail's gauge face
        assert gauge_point(st.wing)[0] - (y_g + s * ta) == pytest.approx(c.flangeway_m, abs=1e-9)
    # before the knuckle the wing rail is the plain rail; no nose before the real point
    st = geo.station(-c.flangeway_m / ta - 0.01)
    assert gauge_point(st.wing)[0] == pytest.approx(y_g, abs=1e-9) and st.nose is None
    assert geo.station(s_p - 0.005).nose is None


def test_parametric_nose_drop_ramps_to_full_height(default_crossing):
    """Reference: the drop schedule (nose_drop_at_point_m at the real point, 0 where the
    nose is nose_full_height_width_m wide), from the slices; tolerance 1e-12 m."""
    cfg, layout = default_crossing
    c = cfg.turnout.crossing
    ta = np.tan(layout.crossing_angle_rad)
    sl = parametric_slices(layout.crossing_angle_rad, c.flangeway_m, c.nose_point_width_m,
                           c.nose_drop_at_point_m, c.nose_full_height_width_m, c.station_spacing_m)
    s_p, s_f = c.nose_point_width_m / ta, c.nose_full_height_width_m / ta
    h = np.interp([s_p, 0.5 * (s_p + s_f), s_f, s_f + 0.1], sl.s_m, sl.nose_drop_m)
    assert h == pytest.approx([c.nose_drop_at_point_m, c.nose_drop_at_point_m / 2, 0.0, 0.0], abs=1e-12)
    assert np.all(np.diff(sl.s_m) > 0) and np.diff(sl.s_m).max() <= c.station_spacing_m + 1e-12


def test_check_rail_flangeway_from_the_config(default_crossing):
    """Reference: the check rail's face (14 mm below the running top, on its +y side)
    stands check_flangeway_m on the gauge side of the running rail's gauge point; 1e-6 m.
    Changing the key moves it by the same amount."""
    cfg, layout = default_crossing
    geo = layout.crossing
    y_g, _ = gauge_point(geo.plain)
    ch = geo.station(0.0).check
    face = _face_at_depth(ch, 0.014, +1)
    assert y_g - face == pytest.approx(cfg.turnout.crossing.check_flangeway_m, abs=1e-6)
    cfg2 = load_config(overrides={"turnout.crossing.check_flangeway_m": 0.045})
    ch2 = build_turnout(cfg2).crossing.station(0.0).check
    assert face - _face_at_depth(ch2, 0.014, +1) == pytest.approx(0.004, abs=1e-6)
    c = cfg.turnout.crossing
    half, flare = c.check_rail_length_m / 2, c.check_rail_flare_length_m
    assert geo.station(half + flare + 0.01).check is None
    assert geo.station(-half - flare + 0.01).check is not None
    # the flares: the flangeway opens linearly to f + opening at the ends (1e-6 m)
    for s, want in ((-half - flare, c.check_flangeway_m + c.check_rail_flare_opening_m),
                    (half + flare / 2, c.check_flangeway_m + c.check_rail_flare_opening_m / 2),
                    (half, c.check_flangeway_m)):
        assert y_g - _face_at_depth(geo.station(s).check, 0.014, +1) == pytest.approx(want, abs=1e-6)
    # along a flare the stations open the flangeway by at most 1.5 mm (interpolated contact)
    st = geo.stations_s_m
    fl = st[(st >= half) & (st <= half + flare)]
    steps = np.diff([geo.check_flangeway_at(x) for x in fl])
    assert fl.size >= 2 and np.all(steps <= 1.5e-3 + 1e-12)


def test_uk_preset_nose_face_runs_at_1_in_9_25():
    """Reference: the UK crossing's name (1:9.25). The nose's diverging face traced at
    10 mm below the slice top in the raw data (s 0.25 to 1.0 m) is fitted by a line:
    slope 1/9.25 within 2 %; the split heads: nose on the gauge side of the wing rail."""
    uk = uk_crossing()
    s_list, y_list = [], []
    for s, sl in zip(uk.crossing.s_m, uk.crossing.slices):
        if 0.25 <= s <= 1.0:
            heads = split_heads(sl)
            assert len(heads) == 2, s
            nose, wing = heads
            assert nose.y_m[-1] < wing.y_m[0]
            s_list.append(s)
            y_list.append(_face_at_depth(nose, 0.010 + nose.z_m.max() - sl.z_m.max(), +1))
    slope = np.polyfit(s_list, y_list, 1)[0]
    assert slope == pytest.approx(1 / 9.25, rel=0.02)
    cfg = load_config(overrides={"turnout.crossing_profile": "uk_crossing", "mbs.contact_law": "multi_hertz"})
    geo = build_turnout(cfg).crossing
    assert geo.source == "uk_crossing"
    st = geo.station(0.5)
    assert st.wing is not None and st.nose is not None and st.check is not None
    assert geo.station(-0.5).nose is None and geo.station(1.5).wing is None
    assert 0.12 < geo.real_point_s_m < 0.15   # first data slice with two heads: 0.1389 m


def test_slices_csv_replaces_the_parametric_crossing(tmp_path):
    """Reference: the file's own numbers, read back through the layout (1e-12)."""
    p = tmp_path / "crossing.csv"
    p.write_text("s_m,wing_offset_m,nose_width_m,nose_drop_m\n-0.3,0.0,0.0,0.0\n0.1,0.054,0.0135,0.005\n"
                 "0.6,0.122,0.081,0.0\n")
    cfg = load_config(overrides={"turnout.crossing.slices_csv": str(p)})
    geo = build_turnout(cfg).crossing
    assert geo.source == str(p)
    assert geo.slices.nose_width_m.to_numpy() == pytest.approx([0.0, 0.0135, 0.081], abs=1e-12)
    y_g, _ = gauge_point(geo.plain)
    assert gauge_point(geo.station(0.35).wing)[0] - y_g == pytest.approx(0.088, abs=1e-9)


@pytest.mark.parametrize("text, words", [
    ("s_m,wing_offset_m,nose_width_m\n0,0,0\n1,0,0\n", "missing column"),
    ("s_m,wing_offset_m,nose_width_m,nose_drop_m\n0,0,0,0\n", "at least 2"),
    ("s_m,wing_offset_m,nose_width_m,nose_drop_m\n0,0,0,0\n-1,0,0,0\n", "increase strictly"),
    ("s_m,wing_offset_m,nose_width_m,nose_drop_m\n0,0,0,0\n1,54,13,5\n", "millimetres"),
])
def test_bad_slices_csv_is_a_config_error(tmp_path, text, words):
    """Bad measured slices: ConfigError naming the key and the file, one line."""
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ConfigError) as err:
        read_crossing_slices_csv(p)
    msg = str(err.value)
    assert "turnout.crossing.slices_csv" in msg and words in msg and "\n" not in msg


def test_nose_full_height_must_exceed_the_point_width():
    """The ramp needs w_full > w_point: ConfigError naming the key."""
    with pytest.raises(ConfigError, match="nose_full_height_width_m"):
        load_config(overrides={"turnout.crossing.nose_full_height_width_m": 0.010})


def test_with_faces_continues_a_short_slice_down_its_sides():
    """Reference: the straight 1:20 continuation, exact; a slice already deep enough is
    returned unchanged."""
    from pipeline.contact.profiles import Profile
    from pipeline.track.crossing import FACE_DEPTH_M, with_faces
    p = Profile(np.array([-0.01, 0.0, 0.01]), np.array([-0.005, 0.0, -0.010]), "short", "rail", "test")
    q = with_faces(p)
    assert q.z_m[0] == pytest.approx(-FACE_DEPTH_M) and q.z_m[-1] == pytest.approx(-FACE_DEPTH_M)
    assert q.y_m[0] == pytest.approx(-0.01 - (FACE_DEPTH_M - 0.005) / 20, abs=1e-15)
    assert q.y_m[-1] == pytest.approx(0.01 + (FACE_DEPTH_M - 0.010) / 20, abs=1e-15)
    deep = with_faces(q)
    assert deep is q and with_faces(None) is None


def test_uk_preset_with_the_kik_piotrowski_law_is_a_config_error():
    """The KP law builds the crossing from wing offsets and nose widths; the UK preset's
    rails are data slices: the config check names the key and the law to use."""
    with pytest.raises(ConfigError) as err:
        load_config(overrides={"turnout.crossing_profile": "uk_crossing",
                               "mbs.contact_law": "kik_piotrowski"})
    assert "turnout.crossing_profile" in str(err.value) and "multi_hertz" in str(err.value)


def _uk_tops():
    """Top heights (m, against the plain rail's top) of the UK crossing's nose and wing
    rail at its slices holding both heads (split_heads: gauge side first)."""
    vp = uk_crossing().crossing
    s, nose, wing = [], [], []
    for si, sl in zip(vp.s_m, vp.slices):
        heads = split_heads(sl)
        if len(heads) >= 2:
            s.append(si)
            nose.append(heads[0].z_m.max())
            wing.append(heads[-1].z_m.max())
    return np.array(s), np.array(nose), np.array(wing)


def test_default_nose_drop_and_ramp_against_the_uk_crossing(default_crossing):
    """Reference: the UK crossing 56E1-R245-1:9.25 of the S&C benchmark (Vollebregt et al.,
    IAVSD 2023; pipeline/data/profiles/uk_crossing), its nose top against the plain rail's
    top: 4.20 mm low 0.164 m past the TNP (25 mm past its first two-head slice at
    0.139 m, where the point's rounding makes the top 9.5 mm low) and rising 14.7 mm/m from
    there to 0.40 m (0.74 mm low), flattening to the plain top at 0.66 m. The default
    parametric nose (1:7.43): 4.0 mm low at its real point, rising linearly to the top
    where it is 50 mm wide, 4.0 mm over 0.283 m = 14.1 mm/m. Tolerances: drop 0.5 mm,
    initial ramp slope 10 %. Not compared (the parametric crossing has no such thing):
    the UK wing rail stands 3.35 mm above the plain top over the transfer (from 0 to
    0.6 m past the TNP; 1.6 mm from 0.6 m before it)."""
    cfg, layout = default_crossing
    c = cfg.turnout.crossing
    s, nose, wing = _uk_tops()
    uk_drop = -np.interp(0.164, s, nose)
    uk_slope = (np.interp(0.40, s, nose) - np.interp(0.164, s, nose)) / (0.40 - 0.164)
    assert uk_drop == pytest.approx(4.20e-3, abs=0.05e-3)
    assert uk_slope == pytest.approx(14.7e-3, rel=0.02)
    assert np.interp(0.3, s, wing) == pytest.approx(3.35e-3, abs=0.05e-3)
    ta = np.tan(layout.crossing_angle_rad)
    ramp = (c.nose_full_height_width_m - c.nose_point_width_m) / ta
    assert c.nose_drop_at_point_m == pytest.approx(uk_drop, abs=0.5e-3)
    assert c.nose_drop_at_point_m / ramp == pytest.approx(uk_slope, rel=0.10)
