"""The FE passage through the stock-to-switch hand-over, in one continuous integration.

Coarse switch-panel model of the default config at x = 4.82 m (as
tests/fe/test_switch_rail_passage.py; stock rail 0, switch rail's running surface from
3.925 m). One wheel at 25 m/s under a constant 75 kN suspension load runs from the
region's entry to past its exit (FEResponseProvider with ``load_ramp_m`` 0.3 m:
pipeline.fe.passage.SharedContact), with a prescribed MBS-like stock/switch split: 0 on
the switch rail up to 3.95 m, 0.4 from 4.00 to 4.10 m (the two-point contact), all of
it from 4.20 m (linear in between).

References, each test: the FE's own displacement record, differenced in time at the
same points (trapezoidal rule of both integrators: (u[n+1] - u[n]) / dt = (v[n] +
v[n+1]) / 2 and (u[n+1] - 2 u[n] + u[n-1]) / dt^2 = (a[n-1] + 2 a[n] + a[n+1]) / 4 for
Newmark, the same to the modal FOH integration's accuracy), and the bearer chain of
scripts/bearer_consistency.py on the two; the prescribed split and the input load; the
second integrator (Newmark on the factorised effective matrix against modal
superposition with the static correction).
"""

import types
from functools import lru_cache

import numpy as np
import pandas as pd
import pytest

from pipeline.fe import structure as fs
from pipeline.fe import wheel_input as wi
from pipeline.fe.mbs_input import mbs_rail_share
from pipeline.fe.passage import SharedContact, running_range, simulate_fe_passage
from pipeline.fe.provider import FEResponseProvider, FEWheel, load_ramp
from pipeline.track.switch_rail_section import FOOT_BOTTOM_Z_M
from pipeline.sensors.bearer import bearer_displacement_ptp

from tests.fe.test_switch_rail_passage import Q0, case  # noqa: E402  (the same coarse model)

SPEED_MPS = 25.0
DT_S = 1e-4
RAMP_M = 0.3


def switch_share(x_m):
    """The prescribed share of the wheel's load on the switch rail at x (module docstring)."""
    return np.interp(x_m, [3.95, 4.00, 4.10, 4.20], [0.0, 0.4, 0.4, 1.0])


@lru_cache
def wheel():
    """(wheel input on the record's grid, its FEWheel with the split)."""
    m, _ = case()
    lo, hi = running_range(m, 0)
    t = np.arange(0.0, (hi - lo + 0.2) / SPEED_MPS, DT_S)
    w = wi.WheelParams()
    z = np.zeros_like(t)
    inp = wi.WheelInput(t, lo + 0.1 + SPEED_MPS * t, z, np.full_like(t, w.mass_kg * wi.GRAVITY_MPS2 - Q0),
                        z, z, np.full_like(t, Q0), z, w)
    return inp, FEWheel("w0_left", 0, inp, switch_share=switch_share(inp.x_m))


def points():
    """(points, directions, names): a sleeper top and the stock- and switch-rail feet
    beside the hand-over, all vertical."""
    m, _ = case()
    xs = np.asarray(m.sleeper_x_m)
    x_sl = float(xs[np.argmin(np.abs(xs - 4.1))])
    part = fs.rail_part(m, "switch")
    p = np.array([[x_sl, m.rail_y_m[0] + 0.3, -0.045],                   # sleeper top beside rail 0
                  [4.15, m.rail_y_m[0], 1e-4],                           # stock-rail foot
                  [4.15, float(part.y_at(4.15)), FOOT_BOTTOM_Z_M + 1e-4]])  # switch-rail foot
    return p, np.tile([0.0, 0.0, 1.0], (3, 1)), ("sleeper", 0, "switch")


@lru_cache
def run(method: str, load_ramp_m: float = RAMP_M):
    """(provider, {field: rows (3, n_t)}) of the wheel (legacy: load_ramp_m 0 with the
    wheel split into the stock- and switch-rail segments at 4.075 m)."""
    m, st = case()
    inp, w = wheel()
    if load_ramp_m > 0:
        wheels = [w]
    else:
        x_sw = float(m.switch_rail["running_x_min_m"]) + 0.15
        wheels = [FEWheel("w0_left", 0, inp, x_range_m=(-np.inf, x_sw)),
                  FEWheel("w0_left_switch", "switch", inp, x_range_m=(x_sw, np.inf))]
    p = FEResponseProvider(m, wheels, inp.time_s, method=method, structure=st, load_ramp_m=load_ramp_m)
    pts, dirs, parts = points()
    op = p._operator(pts, "displacement", dirs, parts)
    return p, p._run({"u": op, "v": op, "a": op})


def differences(obs):
    """Largest misfit of v and a against the differenced displacement, relative to the
    peak |v| and |a| (interior steps)."""
    u, v, a = obs["u"], obs["v"], obs["a"]
    dv = np.diff(u, axis=1) / DT_S - 0.5 * (v[:, 1:] + v[:, :-1])
    da = (u[:, 2:] - 2 * u[:, 1:-1] + u[:, :-2]) / DT_S ** 2 - 0.25 * (a[:, :-2] + 2 * a[:, 1:-1] + a[:, 2:])
    return (np.abs(dv).max(axis=1) / np.abs(v).max(axis=1), np.abs(da).max(axis=1) / np.abs(a).max(axis=1))


def chain_misfit(obs):
    """Bearer-chain (high-pass 0.25 Hz, integrate twice: pipeline.sensors.bearer) peak-to-peak
    of a against that of the second difference of u, relative, per point."""
    u, a = obs["u"], obs["a"]
    d2u = np.zeros_like(u)
    d2u[:, 1:-1] = (u[:, 2:] - 2 * u[:, 1:-1] + u[:, :-2]) / DT_S ** 2
    ia, id2u = (bearer_displacement_ptp(s, 1.0 / DT_S, 0.25) for s in (a, d2u))
    return np.abs(ia / id2u - 1.0)


# the Newmark (direct) runs are the second method: the validation tier (~2 min at load)
@pytest.mark.parametrize("method", [pytest.param("newmark", marks=pytest.mark.validation), "modal"])
def test_track_motion_is_continuous_through_the_hand_over_and_the_exit(method):
    """Displacement, velocity and acceleration at the sleeper and both rail feet are one
    motion over the whole record (entry ramp, hand-over, exit ramp, free run-on).

    Newmark: v and a match the differenced displacement (the integrator's own
    identities) within 1e-6 of their peaks at every step. Modal: the mode-acceleration
    method's v and a are those of the retained modes (the static correction's time
    derivatives are not in them), so the pointwise check holds at the sleeper, away
    from the contact, for v only (2 %). Both: the bearer chain on a and on the second
    difference of u (the sleeper-top feature, scripts/bearer_consistency.py) agrees
    within 1 % at the sleeper (at the rail feet the two differ by the Nyquist-rate
    content that the trapezoidal rule's (1, 2, 1) / 4 average removes from d2u). The same checks on the
    per-segment passages (state dropped at 4.075 m and at the exit) fail by far (the
    test can fail). Measured (printout): Newmark chain misfit <= 0.1 %, modal
    sleeper v 0.95 %, chain <= 1 %; segments: a misfit 381-3794 x the peak."""
    p, obs = run(method)
    ev, ea = differences(obs)
    ec = chain_misfit(obs)
    _, old = run(method, 0.0)
    ev0, ea0 = differences(old)
    ec0 = chain_misfit(old)
    print(f"{method}: v misfit {ev}, a misfit {ea}, chain misfit {ec}; segments: v {ev0}, a {ea0}, chain {ec0}")
    if method == "newmark":
        assert np.all(ev < 1e-6) and np.all(ea < 1e-6)
    else:
        assert ev[0] < 0.02
    assert ec[0] < 0.01
    u = obs["u"]
    assert np.abs(u).max() > 1e-5                                  # the wheel loads the points
    assert np.all(np.abs(u[:, -1]) < 0.05 * np.abs(u).max(axis=1))  # the load has left: the track unloaded
    assert ev0.max() > 1.0 and ec0[0] > 0.03                       # the segments' jumps


def test_load_on_each_rail_part_follows_the_prescribed_split_and_sums_to_Q():
    """Nodal loads of the passage: the switch and stock rails carry share * Q_FE and
    (1 - share) * Q_FE (share: the prescribed split, raised from 0 over the first 0.15 m
    of the switch rail's running surface) at every step with the whole load on the track,
    so the total FE load is Q_FE (1e-9 of Q0); none at the first step and past the exit.

    Q_FE against the input (MBS) Q, the constant 75 kN, through the transfer (x 3.9 -
    4.3 m): within 15 % of Q0, and within 12 % of the same wheel's passage on the stock
    rail alone (the wheel's dynamic response to its load moving, in 10 ms at 25 m/s,
    onto the more compliant switch rail; the static part is compensated,
    SharedContact.compensate). Without the compensation the deviation is larger than
    20 % (the test can fail). Measured: 8.7 kN (11.6 %) from the input, 8.15 kN (10.9 %)
    from the stock-rail passage, 19.8 kN without compensation."""
    m, st = case()
    p, _ = run("modal")
    (_, i0, res), = p.passage_results
    L = res.loads.tocsr()
    sw_nodes = fs.named_nodes(m, fs.rail_part(m, "switch").running_top)
    st_nodes = fs.named_nodes(m, fs.rail_part(m, 0).running_top)
    f_sw = -np.asarray(L[3 * sw_nodes + 2].sum(axis=0)).ravel()
    f_st = -np.asarray(L[3 * st_nodes + 2].sum(axis=0)).ravel()
    q, x = res.contact_force_N, np.asarray(res.x_m)
    lo, hi = running_range(m, 0)
    full = (x >= lo + 0.15 + RAMP_M) & (x <= hi - 0.15 - RAMP_M)
    # the FE switch rail takes load from its running surface's start, raised over the
    # provider's margin (0.15 m): FEWheel.switch_share
    s = switch_share(x) * load_ramp((x - running_range(m, "switch")[0]) / 0.15)
    assert np.abs(f_sw - s * q)[full].max() < 1e-9 * Q0
    assert np.abs(f_st - (1 - s) * q)[full].max() < 1e-9 * Q0
    assert f_sw[0] + f_st[0] == 0 and np.all(f_sw[x > hi - 0.15] + f_st[x > hi - 0.15] == 0)

    (_, _, inp, spec, _), = p._jobs()
    lam = np.asarray(spec.share).sum(axis=1, keepdims=True)
    alone = simulate_fe_passage(m, inp, rail=SharedContact((0,), lam), structure=st, use_lateral_position=True)
    bare = simulate_fe_passage(m, inp, rail=SharedContact(spec.rails, spec.share, compensate=False), structure=st,
                               use_lateral_position=True)
    transfer = full & (x > 3.9) & (x < 4.3)
    d_in = np.abs(f_sw + f_st - res.reference_force_N)[transfer].max()
    d_alone = np.abs(q - alone.contact_force_N)[transfer].max()
    d_bare = np.abs(bare.contact_force_N - alone.contact_force_N)[transfer].max()
    print(f"transfer ({transfer.sum()} steps): |Q_FE - Q| max {d_in:.1f} N, from the stock-rail passage "
          f"{d_alone:.1f} N, uncompensated {d_bare:.1f} N")
    assert transfer.sum() > 100
    assert d_in < 0.15 * Q0 and d_alone < 0.12 * Q0
    assert d_bare > 0.2 * Q0


@pytest.mark.validation
def test_modal_and_newmark_agree_through_the_hand_over():
    """Modal superposition (100 modes + static correction) against Newmark on the factorised
    effective matrix, the same continuous passage, over the steps with the whole load on
    the track: peak contact force within 3 %, RMS difference of the contact force within
    8 % of Q0, peak |u| at the sleeper and both rail feet within 15 %. The tolerances are
    those of this coarse 100-mode basis: the per-segment passages differ by 3.5 % in peak
    Q and 9 % in the sleeper's peak |u| (measured). Measured: peak Q 88.64 vs 90.07 kN
    (1.6 %), RMS dQ 4.34 kN (5.8 %), peak |u| 13.5 / 7.4 / 7.9 %."""
    m, _ = case()
    pm, om = run("modal")
    pn, on = run("newmark")
    (_, _, rm), = pm.passage_results
    (_, _, rn), = pn.passage_results
    x = np.asarray(rm.x_m)
    lo, hi = running_range(m, 0)
    full = (x >= lo + 0.15 + RAMP_M) & (x <= hi - 0.15 - RAMP_M)
    qm, qn = rm.contact_force_N[full], rn.contact_force_N[full]
    du = np.abs(np.abs(om["u"]).max(axis=1) / np.abs(on["u"]).max(axis=1) - 1)
    rms = float(np.sqrt(np.mean((qm - qn) ** 2)))
    print(f"modal vs newmark: peak Q {qm.max():.1f} / {qn.max():.1f} N, RMS dQ {rms:.1f} N, peak |u| misfit {du}")
    assert qm.max() == pytest.approx(qn.max(), rel=0.03)
    assert rms < 0.08 * Q0
    assert np.all(du < 0.15)


def test_shared_contact_input_errors():
    """A share of the wrong shape, negative, or summing above 1, and load on the switch
    rail toe-side of its running surface: ValueError naming the problem."""
    m, st = case()
    inp, _ = wheel()
    n = len(inp.time_s)
    with pytest.raises(ValueError, match=r"share must be \(n_t, 2\)"):
        SharedContact((0, "switch"), np.zeros((n, 3)))
    with pytest.raises(ValueError, match="rows summing to <= 1"):
        SharedContact((0, "switch"), np.full((n, 2), 0.6))
    with pytest.raises(ValueError, match=">= 0"):
        SharedContact((0,), -np.ones((n, 1)))
    bad = SharedContact((0, "switch"), np.column_stack([np.zeros(n), np.ones(n)]))
    with pytest.raises(ValueError, match="outside its running range"):
        simulate_fe_passage(m, inp, rail=bad, structure=st)
    with pytest.raises(ValueError, match="steps"):
        simulate_fe_passage(m, inp, rail=SharedContact((0,), np.ones((n - 1, 1))), structure=st)
    with pytest.raises(ValueError, match="switch_share needs load_ramp_m > 0"):
        FEResponseProvider(m, [wheel()[1]], inp.time_s, structure=st)


def test_mbs_rail_share_is_the_per_part_split_of_the_wheels_load():
    """mbs_rail_share on a hand-made MBS wheel_rail table (two contact points of the left
    wheel, one on the stock and one on the switch rail; the right wheel on plain rail):
    the switch share is Q_switch / (Q_stock + Q_switch) exactly (1e-12), 0 before the
    two-point contact and 1 after it, an instant of contact loss (total below 1 kN) takes
    the neighbours' interpolated share; None for a wheel that never touches the switch
    rail or a table without the ``rail`` column."""
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    q_st = np.array([60e3, 40e3, 0.0, 10e3, 0.0])
    q_sw = np.array([0.0, 20e3, 0.0, 50e3, 60e3])          # t = 0.2: both unloaded (contact loss)
    rows = [pd.DataFrame({"time_s": t, "wheelset": 0, "side": "left", "rail": "stock", "Q_N": q_st}),
            pd.DataFrame({"time_s": t, "wheelset": 0, "side": "left", "rail": "switch", "Q_N": q_sw}),
            pd.DataFrame({"time_s": t, "wheelset": 0, "side": "right", "rail": "plain", "Q_N": 60e3})]
    mbs = types.SimpleNamespace(wheel_rail=pd.concat(rows, ignore_index=True))
    s = mbs_rail_share(mbs, "left", 0, t)
    ref = np.array([0.0, 1 / 3, 0.5 * (1 / 3 + 5 / 6), 5 / 6, 1.0])
    np.testing.assert_allclose(s, ref, atol=1e-12)
    np.testing.assert_allclose(mbs_rail_share(mbs, 0, 0, [0.05]), [1 / 6], atol=1e-12)
    assert mbs_rail_share(mbs, "right", 0, t) is None
    assert mbs_rail_share(types.SimpleNamespace(wheel_rail=mbs.wheel_rail.drop(columns="rail")), "left", 0, t) is None
