"""The switch rail as its own beam in the MBS track (pipeline.track.switch_panel, the
switch-rail parts of pipeline.track.dynamics).

References:
- the condensed seat against the explicit massless-node model (Schur complement, exact);
- two identical beams on shared seats, moving together, against rail 0 of twice the
  section on the plain rail seat (a matrix identity, exact to round-off);
- the switch-rail section against the FE body's figures (pipeline.fe.switch_rail's
  docstring: A = 58 cm^2, I_yy = 1330 cm^4 at full head width).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from pipeline.config.loader import load_config
from pipeline.track import switch_rail_section as fe_switch_rail
from pipeline.track.dynamics import (RailSection, SupportParams, SwitchRailSpec, assemble_track,
                                     condensed_seat)
from pipeline.track.model import route_track_model
from pipeline.track.switch_panel import (SWITCH_FOOT_WIDTH_M, closed_switch_rail_index,
                                         switch_rail_sections, switch_rail_spec)
from pipeline.track.turnout import build_turnout


@pytest.fixture(scope="module")
def config():
    return load_config()


@pytest.fixture(scope="module")
def layout(config):
    return build_turnout(config)


def test_condensed_seat_is_the_schur_complement_of_the_massless_node():
    """K of the condensed seat = K_tt - K_tb K_bb^-1 K_bt of the explicit 4-node model
    (three springs to one node b), to round-off; with equal c/k the condensed dashpots
    are that ratio times K; for two springs, the series rule (c1 k2^2 + c2 k1^2)/(k1+k2)^2."""
    rng = np.random.default_rng(3)
    k = rng.uniform(1e8, 9e8, (5, 3))
    c = rng.uniform(1e4, 9e4, (5, 3))
    Kc, Cc = condensed_seat(k, c)
    for s in range(5):
        full = np.zeros((4, 4))
        for i in range(3):  # spring i between terminal i and node b (index 3)
            e = np.zeros(4)
            e[i], e[3] = 1.0, -1.0
            full += k[s, i] * np.outer(e, e)
        schur = full[:3, :3] - np.outer(full[:3, 3], full[3, :3]) / full[3, 3]
        np.testing.assert_allclose(Kc[s], schur, rtol=1e-12, atol=1e-12 * k.max())
    tau = 1.7e-4
    _, C_eq = condensed_seat(k, tau * k)
    np.testing.assert_allclose(C_eq, tau * Kc, rtol=1e-12, atol=1e-12 * tau * k.max())
    K2, C2 = condensed_seat(k[:, :2], c[:, :2])
    k1, k2, c1, c2 = k[:, 0], k[:, 1], c[:, 0], c[:, 1]
    np.testing.assert_allclose(K2[:, 0, 0], k1 * k2 / (k1 + k2), rtol=1e-12)
    np.testing.assert_allclose(C2[:, 0, 0], (c1 * k2**2 + c2 * k1**2) / (k1 + k2) ** 2, rtol=1e-12)
    np.testing.assert_allclose(C2[:, 0, 1], -C2[:, 0, 0], rtol=1e-12)


def _twin_models():
    """Two identical 60E1 beams on shared seats (share 0.5) over the whole track; the
    plain two-rail track of the same rail on the plain rail seat; the same of twice the
    section."""
    rail = RailSection.uic60()
    x = 0.6 * np.arange(61) - 18.0
    kp, kb, cp, cb = 600e6, 600e6, 50e3, 50e3
    kl_p, kl_b = 150e6, 150e6
    # the plain seat: railpad and baseplate pad in series, each dashpot with its layer's c/k
    seat = kp * kb / (kp + kb)
    seat_c = (cp * kb**2 + cb * kp**2) / (kp + kb) ** 2
    seat_l = kl_p * kl_b / (kl_p + kl_b)
    seat_lc = (cp / kp * kl_p * kl_b**2 + cb / kb * kl_b * kl_p**2) / (kl_p + kl_b) ** 2
    supports = SupportParams(pad_vertical_N_per_m=seat, pad_vertical_damping_N_s_per_m=seat_c,
                             pad_lateral_N_per_m=seat_l, pad_lateral_damping_N_s_per_m=seat_lc,
                             ballast_vertical_N_per_m=100e6, ballast_vertical_damping_N_s_per_m=60e3,
                             ballast_lateral_N_per_m=40e6, sleeper_mass_kg=300.0, rail_foot_width_m=0.15)
    st = np.array([x[0] - 1.0, x[-1] + 1.0])
    spec = SwitchRailSpec(rail=0, x_toe_m=x[0], x_heel_m=x[-1], section_x_m=st,
                          area_m2=np.full(2, rail.area_m2), I_vertical_m4=np.full(2, rail.I_vertical_m4),
                          I_lateral_m4=np.full(2, rail.I_lateral_m4),
                          torsion_constant_m4=np.full(2, rail.torsion_constant_m4), switch_share=0.5,
                          railpad_vertical_N_per_m=kp, railpad_vertical_damping_N_s_per_m=cp,
                          railpad_lateral_N_per_m=kl_p, railpad_lateral_damping_N_s_per_m=cp / kp * kl_p,
                          baseplate_pad_vertical_N_per_m=kb, baseplate_pad_vertical_damping_N_s_per_m=cb,
                          baseplate_pad_lateral_N_per_m=kl_b, baseplate_pad_lateral_damping_N_s_per_m=cb / kb * kl_b,
                          stock_foot_width_m=0.15, switch_foot_width_m=0.15)
    common = dict(n_rails=2, rail_spacing_m=1.507, elements_per_bay=2)
    twin = assemble_track(rail, x, supports, switch_rail=spec, **common)
    plain = assemble_track(rail, x, supports, **common)
    double = dataclasses.replace(rail, area_m2=2 * rail.area_m2, I_vertical_m4=2 * rail.I_vertical_m4,
                                 I_lateral_m4=2 * rail.I_lateral_m4, torsion_constant_m4=2 * rail.torsion_constant_m4)
    return twin, plain, assemble_track(double, x, supports, **common)


def test_twin_beams_moving_together_are_one_beam_of_twice_the_section():
    """Two identical beams on shared seats (switch share 0.5), constrained to move
    together (u_switch = u_stock: the projection P), are rail 0 of twice the section on
    the plain rail seat: P^T K P = K_plain + (rail-0 part of K_double - K_plain), and the
    same for M and C, to 1e-9 of the largest entry. The reference matrices come from the
    plain track's assembly only (the rails' element matrices are linear in the section;
    the seats are the series rule), not from the switch-rail code."""
    twin, plain, double = _twin_models()
    sw = twin.switch_rail
    rows = np.concatenate([twin.rail_dofs.ravel(), twin.sleeper_dofs.ravel(), sw.dofs[:-1].ravel()])
    cols = np.concatenate([plain.rail_dofs.ravel(), plain.sleeper_dofs.ravel(),
                           plain.rail_dofs[0][sw.node[:-1]].ravel()])
    P = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(twin.n_dof, plain.n_dof))
    rail0 = np.zeros(plain.n_dof, bool)
    rail0[plain.rail_dofs[0].ravel()] = True
    for name in ("K", "M", "C"):
        A, B, D = (getattr(m, name).toarray() for m in (twin, plain, double))
        delta = D - B
        # rail elements couple DOFs of one rail only: keep rail 0's block
        expected = B + np.where(np.outer(rail0, rail0), delta, 0.0)
        assert np.abs(delta[np.outer(rail0, ~rail0)]).max(initial=0.0) == 0.0
        got = (P.T @ sp.csr_matrix(A) @ P).toarray()
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * np.abs(expected).max())


def test_route_track_switch_rail_spans_the_panel_and_carries_load(config, layout):
    """On the default diverging route: the switch rail is beside rail 0 (the outer side),
    spans toe to heel within one element, and under a unit load at the FE hotspot
    (x = 4.825 m) deflects more than the stock rail beside it does under the same load
    (its section is 0.44 of 60E1's and it stands on 0.4 of the railpad layer), while the
    stock rail under its own load stays within 5 % of the one-beam track's rail (the
    shared baseplate and the switch rail's bending spread the load)."""
    tr = route_track_model(config, layout, "diverging", elements_per_bay=2, switch_rail_beam=True)
    one = route_track_model(config, layout, "diverging", elements_per_bay=2)
    sw = tr.switch_rail
    assert sw.rail == closed_switch_rail_index(layout, "diverging") == 0
    xs = tr.node_x_m[sw.node]
    assert abs(xs[0] - 0.0) < 0.31 and abs(xs[-1] - layout.switch_slices.x_m.iloc[-1]) < 0.31
    lu = spla.splu(tr.K.tocsc())

    def compliance(model, factor, part):
        idx, w = model.load_vector_indices_weights([4.825], "vertical", rail=0, part=part)
        f = np.zeros(model.n_dof)
        f[idx[0]] = w[0]
        return factor.solve(f)[idx[0]] @ w[0]
    c_switch, c_stock = compliance(tr, lu, 1), compliance(tr, lu, 0)
    c_one = compliance(one, spla.splu(one.K.tocsc()), 0)
    assert c_switch > 1.1 * c_stock > 0
    assert abs(c_stock / c_one - 1) < 0.05


def test_switch_rail_section_is_the_fe_body():
    """At full head width the beam's section is the FE switch-rail body's (A = 58 cm^2,
    I_yy = 1330 cm^4 as pipeline.fe.switch_rail states; 1 %), its foot width the FE
    body's, and the torsion constant scales with A^4/I_p from 60E1's 209.2 cm^4."""
    sec = switch_rail_sections(pd.DataFrame({"s_m": [0.0, 13.0], "head_width_m": [0.01, 0.072],
                                             "height_below_stock_m": [0.014, 0.0]}))
    full = sec.iloc[1]
    assert abs(full.area_m2 / 58e-4 - 1) < 0.01
    assert abs(full.I_vertical_m4 / 1330e-8 - 1) < 0.01
    assert SWITCH_FOOT_WIDTH_M == pytest.approx(fe_switch_rail.FOOT_GAUGE_M + fe_switch_rail.FOOT_FIELD_M)
    # the tip is clamped to the FE body's smallest head width (its "stub")
    assert sec.head_width_used_m.iloc[0] == pytest.approx(fe_switch_rail.min_head_width_m())
    assert 0 < sec.torsion_constant_m4.iloc[0] < sec.torsion_constant_m4.iloc[1] < 209.2e-8


def test_switch_rail_spec_reads_the_config(config, layout):
    """Stiffnesses and dashpots of the seats come from config.track; the share is the
    foot-width ratio 100 / (100 + 150 mm)."""
    spec = switch_rail_spec(config, layout, "diverging")
    assert spec.railpad_vertical_N_per_m == config.track.railpad.stiffness_N_per_m
    assert spec.baseplate_pad_vertical_damping_N_s_per_m == config.track.baseplate_pad.damping_N_s_per_m
    assert spec.switch_share == pytest.approx(0.1 / 0.25)


def test_route_track_follows_the_config_key(layout):
    """route_track_model without the argument takes mbs.switch_rail_beam."""
    on = load_config(overrides={"mbs.switch_rail_beam": True})
    off = load_config(overrides={"mbs.switch_rail_beam": False})
    assert route_track_model(on, layout, "diverging", elements_per_bay=2).switch_rail is not None
    assert route_track_model(off, layout, "diverging", elements_per_bay=2).switch_rail is None
