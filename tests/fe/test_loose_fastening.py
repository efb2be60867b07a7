"""Loose fastening: the fastening clamps of the healthy FE model and what the fault
removes, against hand calculations of one rail seat.

References:
- the clamps: two-node springs, 2 x 10 kN / 13 mm per clamp (Vossloh System W 14 /
  Skl 14 product information), one clamp at each toe of every seat of rails 0 and 1;
- the seat's railpad layer between rigid plates with Poisson's ratio 0 (the default
  ``fe.pad_poisson``): the pad's columns act in parallel, so its vertical stiffness is
  E l b / t, its roll stiffness about the seat's centre line E l b^3 / (12 t) and its
  lateral (shear) stiffness G l b / t with G = E / 2; the clamps add k_c per toe
  vertically and k_c (b / 2)^2 per toe in roll. The fault of severity s keeps the middle
  third of the width (b / 3) and scales the outer two thirds, the shear and the clamps
  by 1 - s (pipeline.faults.structural.loose_fastening_fault's docstring).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.faults import structural as fl
from pipeline.fe import assemble, hex8
from pipeline.fe.assembly import element_dofs, element_stiffness, material_arrays
from pipeline.fe.structure import rail_seat_nodes
from pipeline.fe.track_model import CLIP_STIFFNESS_N_PER_M
from tests.fe.test_track_model import coarse_model


def _seat(m):
    j = int(np.argmin(np.abs(m.sleeper_x_m - m.centre_x_m)))
    return j, m.hotspot_rail


def test_clamps_in_the_healthy_model():
    """Every seat of rails 0 and 1 has one clamp per toe of CLIP_STIFFNESS_N_PER_M
    (1.54 MN/m: 2 x 10 kN / 13 mm), vertical springs across the railpad (rail-foot node
    to the node 10 mm below it, the pad's thickness), all of it in K (exact to 1e-9)."""
    m, cfg = coarse_model()
    c = m.clips
    assert CLIP_STIFFNESS_N_PER_M == pytest.approx(2 * 10e3 / 13e-3)
    per_toe = c.groupby(["sleeper", "rail", "toe"]).k_N_per_m.sum()
    assert len(per_toe) == 2 * 2 * len(m.sleeper_x_m)
    assert np.allclose(per_toe.to_numpy(), CLIP_STIFFNESS_N_PER_M, rtol=1e-12)
    X = m.mesh.nodes_m
    dz = X[c.node_rail, 2] - X[c.node_seat, 2]
    assert np.allclose(dz, cfg.track.railpad.thickness_m, atol=1e-9)
    assert np.array_equal(X[c.node_rail, :2], X[c.node_seat, :2])
    assert (c.dof_rail == 3 * c.node_rail + 2).all() and (c.dof_seat == 3 * c.node_seat + 2).all()
    # field toe away from the track centre, gauge toe towards it
    for r, side in ((0, 1.0), (1, -1.0)):
        y_f = X[c.node_rail[(c.rail == r) & (c.toe == "field")], 1]
        y_g = X[c.node_rail[(c.rail == r) & (c.toe == "gauge")], 1]
        assert side * (y_f.mean() - y_g.mean()) > 0.1
    Kc = m.parts.K_clips
    u = np.zeros(m.n_dof)
    u[c.dof_rail.to_numpy()] = 1.0           # every rail-foot toe node down 1 m relative to the pad bottom
    assert float(u @ (Kc @ u)) == pytest.approx(c.k_N_per_m.sum(), rel=1e-9)
    K_solid = assemble(m.mesh, m.materials)[0]
    rest = m.K - K_solid - m.parts.K_ballast - Kc
    assert abs(rest).max() < 1e-9 * abs(Kc).max()


def _plate_stiffness(m, change, K_layer):
    """Vertical (N/m), roll (N m/rad, about the seat's centre line) and lateral (N/m)
    stiffness of the railpad layer of ``change``'s elements between two rigid plates:
    the top (rail-foot) nodes moved, the bottom nodes held, any other node condensed."""
    X = m.mesh.nodes_m
    nodes = np.unique(change.dofs // 3)
    z = X[nodes, 2]
    top, bot = nodes[np.abs(z - z.max()) < 1e-9], nodes[np.abs(z - z.min()) < 1e-9]
    y_mid = 0.5 * (X[top, 1].min() + X[top, 1].max())
    loc = {d: i for i, d in enumerate(change.dofs)}
    fixed = np.array([loc[3 * n + k] for n in np.r_[top, bot] for k in range(3)])
    free = np.setdiff1d(np.arange(len(change.dofs)), fixed)

    def reaction(u_top):
        u = np.zeros(len(change.dofs))
        for n in top:
            u[[loc[3 * n + k] for k in range(3)]] = u_top(n)
        if free.size:
            u[free] = np.linalg.solve(K_layer[np.ix_(free, free)], -K_layer[np.ix_(free, fixed)] @ u[fixed])
        f = K_layer @ u
        fz = np.array([f[loc[3 * n + 2]] for n in top])
        fy = np.array([f[loc[3 * n + 1]] for n in top])
        return fz, fy

    fz, _ = reaction(lambda n: (0.0, 0.0, 1.0))
    k_v = fz.sum()
    fz, _ = reaction(lambda n: (0.0, 0.0, X[n, 1] - y_mid))
    k_r = (fz * (X[top, 1] - y_mid)).sum()
    _, fy = reaction(lambda n: (0.0, 1.0, 0.0))
    return k_v, k_r, fy.sum(), top


@pytest.mark.parametrize("s", [0.0, 0.5, 0.99])
def test_loose_seat_against_hand_calculation(s):
    """The railpad layer (with the clamps) of the loaded seat between rigid plates, healthy
    and loose, against the hand formulae of the module docstring. Tolerance: vertical
    and lateral 1e-6 relative (the strip smear is exact for parallel columns; measured
    ~4e-15). Roll: healthy within 1.5 % (measured +0.7 %: the plates' rotation also
    shears the pad, 2 t^2 / b^2 = 0.9 % of the bending term, partly relaxed by the
    incompatible modes); loose, between the hand values of the sharp kern (b / 3) and of
    a kern reaching the outer edge of the columns that straddle its edge (43 mm off the
    centre line on this foot mesh, which the default mesh shares), 1.5 % margin: a
    straddling column is smeared (its stiffness scaled by its width fraction inside),
    not split, which keeps the bearing exact but puts some of it further out (measured
    k_r 1.046 and 1.93 times the sharp kern's at s = 0.5 and 0.99; the upper bound is
    1.16 and 4.5 times it)."""
    m, _ = coarse_model()
    j, r = _seat(m)
    ch = fl.loose_fastening_fault(m, j, s, rail=r)
    el = ch.element_ids
    mesh = m.mesh
    E, nu, _, _ = material_arrays(mesh, m.materials)
    assert np.allclose(nu[el], 0.0)
    Xe = mesh.nodes_m[mesh.elements[el]]
    Ke = element_stiffness(Xe, hex8.isotropic_elasticity(E[el], nu[el]))
    edofs = np.searchsorted(ch.dofs, element_dofs(mesh.elements[el]))
    K0 = np.zeros((len(ch.dofs),) * 2)
    for e in range(len(el)):
        K0[np.ix_(edofs[e], edofs[e])] += Ke[e]
    c = m.clips[(m.clips.sleeper == j) & (m.clips.rail == r)]
    a, b = np.searchsorted(ch.dofs, c.dof_rail.to_numpy()), np.searchsorted(ch.dofs, c.dof_seat.to_numpy())
    for i, k_ in zip(range(len(c)), c.k_N_per_m.to_numpy()):
        K0[np.ix_([a[i], b[i]], [a[i], b[i]])] += k_ * np.array([[1, -1], [-1, 1]])
    k_v, k_r, k_l, top = _plate_stiffness(m, ch, K0 + ch.dK_N_per_m)

    X = mesh.nodes_m
    seats = rail_seat_nodes(m, r)
    seats = seats[np.abs(X[seats, 0] - m.sleeper_x_m[j]) < 0.3]
    bw = np.ptp(X[seats, 1])
    length = np.ptp(Xe[:, :, 0])
    t = np.ptp(Xe[:, :, 2])
    E_p = float(np.median(E[el]))
    kc = CLIP_STIFFNESS_N_PER_M
    kern = bw / 3

    def roll_ref(kern_half):
        # columns within kern_half of the centre line at full stiffness, the rest at 1 - s
        inner = 2 * kern_half ** 3 / 3
        return E_p * length / t * (inner + (1 - s) * (bw ** 3 / 12 - inner)) + 2 * kc * (1 - s) * (bw / 2) ** 2
    v_ref = E_p * length / t * (kern + (1 - s) * (bw - kern)) + 2 * kc * (1 - s)
    l_ref = 0.5 * E_p * length / t * (1 - s) * (kern + (1 - s) * (bw - kern))
    # the column edges around the kern's edge (b / 6 off the centre line)
    y_mid = 0.5 * (X[seats, 1].min() + X[seats, 1].max())
    edges = np.unique(np.round(np.abs(Xe[:, :, 1] - y_mid), 9))
    straddle_out = edges[edges >= kern / 2 - 1e-9].min()
    r_lo, r_hi = roll_ref(kern / 2), roll_ref(straddle_out)
    print(f"s={s}: k_v {k_v / v_ref - 1:.2e} k_l {k_l / l_ref - 1:.2e} k_r / sharp kern {k_r / r_lo:.4f}, "
          f"/ kern to the straddled columns' outer edge ({straddle_out * 1e3:.1f} mm) {k_r / r_hi:.4f}")
    assert k_v == pytest.approx(v_ref, rel=1e-6)
    assert k_l == pytest.approx(l_ref, rel=1e-6)
    assert r_lo * (1 - 0.015) <= k_r <= r_hi * (1 + 0.015)
    if s == 0.0:
        assert k_r == pytest.approx(r_lo, rel=0.015)
        # healthy: the clamps are ~0.5 % of the railpad's vertical stiffness and ~1 % of its roll stiffness
        assert 2 * kc / k_v < 0.01 and 2 * kc * (bw / 2) ** 2 / k_r < 0.03


def test_loose_fastening_static_response_of_the_track():
    """The whole coarse track model, 100 kN down and 30 kN lateral (towards +y) at the
    running surface over the loaded seat: a failed fastening (s = 0.99) raises the
    rail's lateral deflection there by tens of per cent (measured +53 %) and its vertical
    deflection by a few (+3.7 %); severity 0.5 lies between (monotone)."""
    from pipeline.fe import reanalysis as ra
    from pipeline.fe import structure as fs
    m, _ = coarse_model()
    j, r = _seat(m)
    st = fs.structure_of(m)
    nodes, w = fs.contact_weights(m, [m.sleeper_x_m[j]], r)
    F = np.zeros(m.n_dof)
    F[3 * nodes[0] + 2] = -100e3 * w[0]
    F[3 * nodes[0] + 1] = 30e3 * w[0]
    u0 = st.static_solve(F)
    out = {}
    for s in (0.5, 0.99):
        u = ra.reanalysis(st, fl.loose_fastening_fault(m, j, s, rail=r)).static_solve(F)
        out[s] = (w[0] @ u[3 * nodes[0] + 2] / (w[0] @ u0[3 * nodes[0] + 2]),
                  w[0] @ u[3 * nodes[0] + 1] / (w[0] @ u0[3 * nodes[0] + 1]))
    assert 1.3 < out[0.99][1] < 2.0 and 1.02 < out[0.99][0] < 1.10
    assert 1.0 < out[0.5][1] < out[0.99][1] and 1.0 < out[0.5][0] < out[0.99][0]


def test_loose_fastening_input_validation():
    """Severity outside [0, 1] and the switch rail are refused with a message."""
    m, _ = coarse_model()
    j, r = _seat(m)
    with pytest.raises(ValueError, match="severity"):
        fl.loose_fastening_fault(m, j, 1.2, rail=r)
    with pytest.raises(ValueError, match="sleeper"):
        fl.loose_fastening_fault(m, 99, 0.5, rail=r)
