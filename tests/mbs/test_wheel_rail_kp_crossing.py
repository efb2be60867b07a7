"""The Kik-Piotrowski law at the crossing: the wing rail, the nose and the check rail as
strips (pipeline.contact.kp_wheel nose_strips / check_rail_strips, the wing as the
moved plain head), checked against the crossing geometry the contact tables use
(pipeline.track.crossing.CrossingGeometry.station and pipeline.contact.crossing's
contact search), and the compiled law against its numpy reference there.
"""

import numpy as np
import pytest

exu = pytest.importorskip("exudyn")

from pipeline.config import load_config  # noqa: E402
from pipeline.contact.crossing import (crossing_stations, crossing_table,  # noqa: E402
                                       wheel_with_back_face)
from pipeline.contact.kp_wheel import KR_YG  # noqa: E402
from pipeline.contact.profiles import s1002  # noqa: E402
from pipeline.mbs.passage import _extended_layout  # noqa: E402
from pipeline.mbs.track_coupling import NoWheelRailForces  # noqa: E402
from pipeline.mbs.vehicle_model import build_vehicle_model  # noqa: E402
from pipeline.mbs.wheel_rail import (KPContactLaw, RouteFrame, _gap_yawed_numpy,  # noqa: E402
                                     _kp_parts_numpy, build_kp_track)
from pipeline.mbs.wheel_rail_compiled import CompiledKPWheelRail  # noqa: E402
from pipeline.track.crossing import CHECK, NOSE, WING  # noqa: E402
from pipeline.track.turnout import build_turnout  # noqa: E402
from pipeline.vehicle import manchester_passenger  # noqa: E402

REL = 1e-9


@pytest.fixture(scope="module")
def crossing_track():
    """Default config and layout (lengthened as for the passage), the diverging route's
    Kik-Piotrowski rails with the default parametric crossing."""
    cfg = load_config()
    cfg, layout, _ = _extended_layout(cfg, build_turnout(cfg), 20.0)
    return cfg, layout, build_kp_track(s1002(), layout, "diverging")


def _exact_nose_z(plain, y_g, width, drop, y):
    """The nose surface of pipeline.track.crossing._nose evaluated pointwise (its Profile
    samples the ridge, which linear interpolation then chamfers by up to ~20 um)."""
    j = int(np.argmax(plain.z_m))
    y_top, z_top = plain.y_m[j], plain.z_m[j]

    def own(v):
        return np.where(v <= y_top, np.interp(v, plain.y_m, plain.z_m), z_top)
    return np.minimum(own(y), own(2 * y_g + width - y)) - drop


def test_strips_lie_on_the_crossing_geometry(crossing_track):
    """Reference: CrossingGeometry.station (the profiles the contact tables are built
    from). At stations before the real point, at the transfer and on the full nose, every
    strip centre of the wing rail and the check rail lies on its station profile within
    1 um normal to the surface (the strips' cubic spline against the profile's linear
    interpolation: 0.8 um measured); the nose's strips on the nose surface within 1 um, and on the sampled nose
    profile within 25 um (its chamfered ridge)."""
    _, layout, tk = crossing_track
    geo, rail = layout.crossing, tk.rail
    seen = set()
    for loc in (-1.5, -0.3, 0.1, 0.2, 0.21, 0.3, 0.45):
        s = tk.crossing_tnp_s_m + loc
        st = geo.station(loc)
        for side in (0, 1):
            for pid, (y, w, sl, z) in _kp_parts_numpy(rail, tk, s, side):
                seen.add(pid)
                prof = {WING: st.wing, NOSE: st.nose, CHECK: st.check}[pid] if (side, pid) != (1, 0) \
                    else geo.plain
                if pid == WING and side == 0 and st.wing is None:
                    prof = geo.plain
                inside = (y > prof.y_m[0]) & (y < prof.y_m[-1])
                assert inside.sum() > 100
                zp = np.interp(y[inside], prof.y_m, prof.z_m)
                if pid == NOSE:
                    d_w = np.interp(s, rail.cross_s, rail.cross_width)
                    h_n = np.interp(s, rail.cross_s, rail.cross_drop)
                    ze = _exact_nose_z(geo.plain, rail.reals[KR_YG], d_w, h_n, y[inside])
                    assert np.abs(z[inside] - ze).max() < 1e-6, (loc, pid)
                    assert np.abs(z[inside] - zp).max() < 25e-6, (loc, pid)
                    assert np.all(np.diff(y) > 0)          # ordered across the ridge
                else:
                    # normal to the surface: the check rail's face stands at ~87 deg
                    normal = np.abs(z[inside] - zp) / np.hypot(1.0, sl[inside])
                    assert normal.max() < 1e-6, (loc, side, pid)
    assert seen == {WING, NOSE, CHECK}


def test_rigid_contact_agrees_with_the_crossing_tables(crossing_track):
    """Reference: the contact tables' rigid-contact search on the crossing stations
    (pipeline.contact.crossing.crossing_table, the wheel continued up its inner face),
    an independent search on the station profiles.

    * Running rails: at the table's rigid pose (roll, axle height) for each lateral shift,
      the part with the smallest KP gap of each side is the table's contact part (wing,
      nose, running rail), and that gap is 0: within 2.5 um at 90 % of the poses, within
      30 um at all. The largest departures (10-28 um) are where the kink between the
      wheel's tread and its field-side chamfer bears on the wing rail's gauge corner
      (0.15 m past the TNP, the wheelset 6-12 mm towards the wing): the KP wheel is a cubic
      spline of the profile points, which rounds that kink.
    * Check rail: once the back of the flange bears on it the table's rigid pose rests on
      that steep face (60-86 deg) and its vertical gaps scatter by ~100 um between grid
      points (1 um of lateral tolerance on the face), so the comparison there is where
      the flangeway closes: the first lateral shift with a check-rail contact agrees within
      one grid step (0.1 mm) - the KP check-rail gap changes sign within a step of the
      table's first check-rail entry."""
    _, layout, tk = crossing_track
    loc = np.array([-1.0, 0.15, 0.21, 0.3])
    st, ids = crossing_stations(layout.crossing, tk.crossing_tnp_s_m, gauge_m=layout.gauge_m,
                                stations_s_m=loc)
    with np.errstate(invalid="ignore"):
        tab = crossing_table(wheel_with_back_face(s1002()), st, ids, n_y=241,
                             y_range_m=(-0.012, 0.012))
    rail = tk.rail
    n_wing = n_nose = 0
    errs = []
    for j, l in enumerate(loc):
        s = tk.crossing_tnp_s_m + l
        first_check_table = first_check_kp = None
        for iy, y in enumerate(tab.y_m):
            roll, az = tab.roll_rad[j, iy], tab.axle_z_m[j, iy]
            for side in (0, 1):
                sgn = 1.0 if side == 0 else -1.0
                gaps = {pid: _gap_yawed_numpy(rail, ys, zs, sgn, y, roll, 0.0)[0].min() + az
                        for pid, (ys, _, _, zs) in _kp_parts_numpy(rail, tk, s, side)}
                part = tab.part[j, side, iy]
                gv = np.where(part >= 0, tab.values["gap_m"][j, side, iy], np.inf)
                if side == 1 and CHECK in gaps:
                    if first_check_table is None and (part == CHECK).any():
                        first_check_table = y
                    if first_check_kp is None and gaps[CHECK] <= 0.0:
                        first_check_kp = y
                    if (part == CHECK).any():
                        continue
                primary = int(part[int(np.argmin(gv))])
                assert min(gaps, key=gaps.get) == primary, (l, y, side, gaps, part)
                errs.append(abs(gaps[primary]))
                if side == 0:
                    n_wing += primary == WING
                    n_nose += primary == NOSE
        assert first_check_table is not None and first_check_kp is not None, l
        assert abs(first_check_kp - first_check_table) <= 1.01 * (tab.y_m[1] - tab.y_m[0]), \
            (l, first_check_kp, first_check_table)
    # measured: median 0.04 um, 90th percentile 1.9 um, largest 27.5 um
    assert np.percentile(errs, 90) < 2.5e-6 and max(errs) < 30e-6
    assert n_wing >= 100 and n_nose >= 100


#: the leading wheelset's states (node coordinates and velocities, rail displacement
#: under each wheel and part, m) in a Kik-Piotrowski passage of the default diverging
#: facing run from the leading axle 1 m past the toe (route start s0 = 1 m - the vehicle's
#: half length), recorded at 1 ms on branch kp-crossing (scratch script
#: kp_cross_pass.py): the check rail's entry, the wing rail, the wing-to-nose transfer
#: and the nose
S0_M = 1.0 - 10.78
CROSSING_STATES = (
    # t = 1.661750 s, -2.050 m from the TNP
    (np.array([18.398159837494074, -1.1740456556075483, -0.0001247404788577796, 0.0001922105499294398, 0.10728813048019059, 39.83989617637825]),
     np.array([11.014565764254886, -1.5203002296755082, -0.051503838952619, -0.1027306148111834, 0.02107670910246103, 23.774551168360155]),
     np.array([[-0.0004403435442679596, -0.0004403435442679596], [-0.00015737445056941208, -0.00015737445056941208]]),
     np.array([[0.0006687375425994609, 0.0006687375425994609], [0.0012897694915150052, 0.0012897694915150052]])),
    # t = 1.756125 s, -1.000 m from the TNP
    (np.array([19.439639401154267, -1.3067685279773926, -0.00031502119673114707, 0.0001264687184953719, 0.11345860031282162, 42.10558250204119]),
     np.array([11.007204546595734, -1.332748930967048, 0.003576145297812822, -0.015790874934868828, 0.06856554749165371, 23.987132483186567]),
     np.array([[-0.00045251460645291783, -0.00045251460645291783], [-0.00029482752309860426, -0.00029482752309860426]]),
     np.array([[5.7802246889936304e-05, 5.7802246889936304e-05], [0.00043751290634480285, 0.00043751290634480285]])),
    # t = 1.863219 s, +0.190 m from the TNP
    (np.array([20.61725934798858, -1.4616757007260495, -0.0017488427634683942, -0.0017621862119011676, 0.12042302935657344, 44.67239498089483]),
     np.array([10.992022758748, -1.403107293609936, -0.03876361811544065, -0.062122004274558766, 0.04206496553449289, 23.98981598028806]),
     np.array([[-0.00047961009381004805, -0.00047961009381004805], [-0.00030008275636982145, -0.00030008275636982145]]),
     np.array([[0.00011062152348173842, 0.00011062152348173842], [0.00048155718869537836, 0.00048155718869537836]])),
    # t = 1.864719 s, +0.205 m from the TNP
    (np.array([20.631002348408842, -1.4634320687042854, -0.0017723574711486067, -0.001813094651618153, 0.12047864783532637, 44.70236998238583]),
     np.array([10.99569135459813, -1.4074076057238378, 0.006600751772218864, -0.012398913637330046, 0.04578762880824195, 23.97612981921136]),
     np.array([[-0.0007100569426310428, -0.0007100569426310428], [-0.00028738487159540806, -0.00028738487159540806]]),
     np.array([[0.00014906593521470687, 0.00014906593521470687], [0.000547424217248457, 0.000547424217248457]])),
    # t = 1.865719 s, +0.215 m from the TNP
    (np.array([20.64199789247227, -1.46484249893029, -0.0017420491081878002, -0.0017979704935141847, 0.12052378112945815, 44.72634929904186]),
     np.array([10.995269192215723, -1.4140017079480598, 0.05349599466565147, 0.042230113561177486, 0.04416936521781213, 23.982993500738242]),
     np.array([[-0.0008579715601790365, -0.0008579715601790365], [-0.00027121620648907406, -0.00027121620648907406]]),
     np.array([[0.0001732221221157629, 0.0001732221221157629], [0.0006207959512676054, 0.0006207959512676054]])),
    # t = 1.868719 s, +0.250 m from the TNP
    (np.array([20.67498435775994, -1.4691440729213758, -0.0014647824383263526, -0.0015267965436420248, 0.12065048024671607, 44.798303506953005]),
     np.array([10.995794259806724, -1.4582791679225857, 0.11844662960875887, 0.12529629938375364, 0.04174746365429198, 23.983324678379322]),
     np.array([[-0.0009543677365216632, -0.0009543677365216632], [-0.000205301194162704, -0.000205301194162704]]),
     np.array([[0.0003079637967606632, 0.0003079637967606632], [0.0008762349331494144, 0.0008762349331494144]])),
    # t = 1.882719 s, +0.400 m from the TNP
    (np.array([20.823389355501458, -1.4903394689856666, -0.0001911244233671288, 0.0003106973188285095, 0.12147706270755078, 45.12120026493239]),
     np.array([10.981545323709389, -1.6210265918505704, -0.01987637320254302, 0.008038291504628562, 0.08561890517760014, 23.84887081868681]),
     np.array([[-0.00022967544317629518, -0.00022967544317629518], [-0.00030827030519226325, -0.00030827030519226325]]),
     np.array([[0.00021744817297057067, 0.00021744817297057067], [0.0005154920339016273, 0.0005154920339016273]])),
)


def test_compiled_law_equals_reference_through_the_crossing(crossing_track):
    """Reference: KPContactLaw.evaluate (numpy). At the recorded passage states across the
    crossing (CROSSING_STATES) and at each of them moved by -2, +2 and +4 mm laterally
    (more flange and check-rail contact): forces, moments, rail forces per part and the
    per-contact normal forces, parts and activity agree within 1e-9 of each output's
    largest value; the wing rail, the nose and the check rail all carry load."""
    cfg, layout, tk = crossing_track
    r = layout.routes[layout.routes.route == "diverging"]
    frame = RouteFrame.from_plan(r.s_m.to_numpy(), r.x_m.to_numpy(), r.y_m.to_numpy(),
                                 r.heading_rad.to_numpy(), 1, S0_M)
    model = build_vehicle_model(manchester_passenger(), NoWheelRailForces(),
                                speed_mps=cfg.scenario.speed_mps)
    q = np.array([c[0] for c in CROSSING_STATES])
    v = np.array([c[1] for c in CROSSING_STATES])
    rz = np.array([c[2] for c in CROSSING_STATES])
    ry = np.array([c[3] for c in CROSSING_STATES])
    shifts = np.array([0.0, -0.002, 0.002, 0.004])
    q = np.repeat(q, shifts.size, axis=0)
    q[:, 1] += np.tile(shifts, len(CROSSING_STATES))
    v, rz, ry = (np.repeat(a, shifts.size, axis=0) for a in (v, rz, ry))
    states = model.coupling.wheelset_state(0.0, q, v)
    law = KPContactLaw(tk, frame, friction=cfg.scenario.friction,
                       shear_modulus_Pa=cfg.track.rail_material.shear_modulus_Pa,
                       poisson=cfg.track.rail_material.poisson)
    ref = law.evaluate(states, rz, ry, details=True)
    got = CompiledKPWheelRail(law).evaluate(states, rz, ry, details=True)
    for a, b, name in zip(ref[:4], got[:4], ("force", "moment", "rail_fz", "rail_fy")):
        scale = np.abs(a).max()
        assert np.abs(a - b).max() <= REL * scale, (name, np.abs(a - b).max() / scale)
    for k in ("N_N", "rail_part_fz_N"):
        scale = np.abs(ref[5][k]).max()
        assert np.abs(ref[5][k] - got[5][k]).max() <= REL * scale, k
    assert np.array_equal(ref[5]["active"], got[5]["active"])
    assert np.array_equal(ref[5]["part"], got[5]["part"])
    loaded = {int(p) for p in np.unique(ref[5]["part"][ref[5]["N_N"] > 1e3])}
    assert {WING, NOSE, CHECK} <= loaded
    # the recorded states' static-order loads (no state is an artefact of the shifts)
    assert 20e3 < np.abs(ref[0][::shifts.size, 2]).min() and np.abs(ref[0][::shifts.size, 2]).max() < 400e3
