"""Structural faults: physically expected direction of the change, and re-analysis
reusing the healthy factorisation / modal basis against a full re-analysis."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from pipeline.faults import structural as fl
from pipeline.fe import reanalysis as ra
from pipeline.fe import passage as ps
from pipeline.fe import structure as fs
from pipeline.fe import response as rs
from tests.fe.test_passage import SEC, foot_points, irregularity, mbs_input, small_case

J = 3  # the sleeper under test (centre of the 6-bay model)


def _load(m, x, Q=100e3, Y=0.0):
    nodes, w = fs.contact_weights(m, [x])
    F = np.zeros(m.mesh.n_dof)
    F[3 * nodes[0] + 2] = -Q * w[0]
    F[3 * nodes[0] + 1] = Y * w[0]
    return F, nodes[0], w[0]


def _faults(m):
    xs = m.sleeper_x_m[J]
    return {"pad": fl.pad_fault(m, J, 0.5),
            "voided": fl.voided_sleeper_fault(m, J, 1.0),
            "crack": fl.crack_fault(m, xs + 0.3, depth_m=0.03, length_m=0.2, severity=0.9),
            "loose": fl.loose_fastening_fault(m, J, 0.9)}


@lru_cache(maxsize=None)
def _static_cases():
    m, st, _ = small_case()
    xs = m.sleeper_x_m[J]
    F, nodes, w = _load(m, xs, Y=30e3)
    pts = np.r_[foot_points(m, [xs + 0.3, xs]), [[xs + 0.3, 0.0, SEC["height_m"] - 0.02]]]
    rp = rs.response_points(m.mesh, m.materials, pts)
    out = {"healthy": (st.static_solve(F), None)}
    for k, ch in _faults(m).items():
        out[k] = (ra.reanalysis(st, ch).static_solve(F), ra.full_reanalysis(st, ch).static_solve(F))
    return m, out, nodes, w, rp


@pytest.mark.parametrize("kind", ["pad", "voided", "crack", "loose"])
def test_static_reuse_reanalysis_equals_full(kind):
    """Woodbury on the healthy factorisation against a refactorised faulted K (reference:
    the full re-analysis; tolerance 2 %, measured ~1e-11 relative: the identity is exact)."""
    _, out, _, _, _ = _static_cases()
    u_reuse, u_full = out[kind]
    assert np.abs(u_reuse - u_full).max() < 0.02 * np.abs(u_full).max()
    assert np.abs(u_reuse - u_full).max() < 1e-8 * np.abs(u_full).max()


def test_faults_change_static_response_in_expected_direction():
    """100 kN vertical + 30 kN lateral over sleeper 3. Expected (physics): a railpad at
    half stiffness and a voided sleeper raise the rail deflection above that sleeper
    (measured +4.9 %, +63 %); a crack (E x 0.1 in the top 30 mm of the head over 0.2 m)
    changes the head strain at the crack far more than the foot strain under the load
    0.3 m away (measured x3.6 against x0.85); a loose fastening of severity 0.9 (the
    pad's shear x 0.1, its toe strips outside the middle third x 0.1: this toy model has
    no clamps) raises the lateral deflection under the load (measured +4.2 %) and the
    vertical one (+7.1 %: 90 % of the bearing of two thirds of the pad's width lost,
    more than halving the whole pad, +4.9 %)."""
    m, out, nodes, w, rp = _static_cases()
    wz = {k: w @ v[0][3 * nodes + 2] for k, v in out.items()}
    wy = {k: w @ v[0][3 * nodes + 1] for k, v in out.items()}
    assert wz["pad"] < 1.02 * wz["healthy"] < 0            # larger downward deflection
    assert wz["voided"] < 1.3 * wz["healthy"]
    eps = {k: rs.static_point_response(rp, v[0])[1][:, 0] for k, v in out.items()}
    head = abs(eps["crack"][2] / eps["healthy"][2] - 1)
    far = abs(eps["crack"][1] / eps["healthy"][1] - 1)
    assert head > 0.2 and head > 5 * far
    assert abs(wy["loose"]) > 1.02 * abs(wy["healthy"])
    assert 1.03 < wz["loose"] / wz["healthy"] < 1.15


@lru_cache(maxsize=None)
def _passages():
    m, st, _ = small_case()
    inp = mbs_input(0.01, start_offset_m=0.45)           # over sleeper 3 at t = 5 ms
    xs = m.sleeper_x_m[J]
    pts = np.r_[foot_points(m, [xs]), [[xs, 0.0, -0.1]]]           # rail foot, sleeper
    rp = rs.response_points(m.mesh, m.materials, pts, names=["foot", "sleeper"])
    ch = fl.voided_sleeper_fault(m, J, 1.0)
    reuse = ra.reanalysis(st, ch)
    full = ra.full_reanalysis(st, ch, n_modes=100)
    run = lambda s, meth: rs.point_responses(ps.simulate_fe_passage(
        m, inp, method=meth, structure=s, observe=rp.operator, irregularity=irregularity), rp)
    res = {(lab, meth): run(s, meth) for lab, s in (("healthy", st), ("reuse", reuse), ("full", full))
           for meth in ("modal", "newmark") if not (lab == "healthy" and meth == "modal")}
    return res, st, reuse


@pytest.mark.parametrize("method", ["modal", "newmark"])
def test_passage_reuse_reanalysis_agrees_with_full_within_2_percent(method):
    """Voided sleeper, passage over it: the reuse re-analysis (Newmark: Woodbury on the
    healthy effective factorisation; modal: Ritz basis = healthy 100 modes + fault static
    vectors, Ritz modes up to the healthy basis's highest frequency, Woodbury static
    correction) against the full re-analysis (refactorised, new eigensolution of 100
    modes). Tolerance 2 % (issue 6) on peak foot strain, peak rail deflection and RMS
    sleeper acceleration. Measured: Newmark ~1e-12, modal ~1e-6 (1.5 % before the Ritz
    modes were cut at the healthy basis's frequency, 2026-12-13)."""
    res, _, _ = _passages()
    a, b = res[("reuse", method)], res[("full", method)]
    assert a.strain[:, 0, 0].max() == pytest.approx(b.strain[:, 0, 0].max(), rel=0.02)
    assert a.displacement_m[:, 0, 2].min() == pytest.approx(b.displacement_m[:, 0, 2].min(), rel=0.02)
    rms = lambda r: np.sqrt(np.mean(r.acceleration_mps2[:, 1, 2] ** 2))
    assert rms(a) == pytest.approx(rms(b), rel=0.02)


def test_voided_sleeper_passage_changes_deflection_and_sleeper_acceleration():
    """Physics: with its ballast gone the sleeper hangs from the rail, so the rail above
    it deflects more under the passing wheel and the sleeper's vertical acceleration
    changes (measured deflection +74 %, RMS acceleration changed by > 10 %)."""
    res, _, _ = _passages()
    h, f = res[("healthy", "newmark")], res[("reuse", "newmark")]
    assert f.displacement_m[:, 0, 2].min() < 1.3 * h.displacement_m[:, 0, 2].min()
    rms = lambda r: np.sqrt(np.mean(r.acceleration_mps2[:, 1, 2] ** 2))
    assert abs(rms(f) / rms(h) - 1) > 0.1


def test_reuse_does_not_refactorise():
    """The faulted Newmark solver wraps the healthy factorisation object (no new LU)
    and the low-rank update has the rank of the change (21 nodes x 3 springs = 63)."""
    _, st, reuse = _passages()
    dt = 1e-4
    solver = reuse.newmark_solver(dt)
    assert solver.factor is st.newmark_solver(dt)
    assert solver.rank == 63


def test_fault_input_validation():
    """Severity outside [0, 1], sleeper out of range, empty crack region: ValueError."""
    m, _, _ = small_case()
    with pytest.raises(ValueError, match="severity"):
        fl.pad_fault(m, J, 1.5)
    with pytest.raises(ValueError, match="sleeper"):
        fl.voided_sleeper_fault(m, 99, 0.5)
    with pytest.raises(ValueError, match="no elements"):
        fl.crack_fault(m, 100.0, 0.01, 0.05, 0.5)


def test_crack_smaller_than_the_elements_is_smeared():
    """A crack that contains no element centroid (10 mm deep, 20 mm long against the
    small model's elements) is smeared into the elements it overlaps instead of being
    refused. Reference: the bounds of the smeared modulus: a partly cracked element is
    softer than a sound one and stiffer than one cracked through (the same elements at
    E (1 - s)), so the static head deflection under a wheel load on the crack lies
    between the healthy one and that of the through-cracked elements, and grows with
    the severity."""
    m, st, _ = small_case()
    x0 = m.sleeper_x_m[J] + 0.3
    F, nodes, w = _load(m, x0)
    small = {s: fl.crack_fault(m, x0, depth_m=0.01, length_m=0.02, severity=s) for s in (0.3, 0.9)}
    el = small[0.9].element_ids
    assert el.size > 0
    through = fl._element_change(m, el, lambda D: 0.1 * D, "crack", {})
    wz = {k: w @ ra.reanalysis(st, ch).static_solve(F)[3 * nodes + 2] for k, ch in small.items()}
    wz["healthy"] = w @ st.static_solve(F)[3 * nodes + 2]
    wz["through"] = w @ ra.reanalysis(st, through).static_solve(F)[3 * nodes + 2]
    print({k: f"{v * 1e3:.5f} mm" for k, v in wz.items()})
    assert wz["through"] < wz[0.9] < wz[0.3] < wz["healthy"] < 0


@pytest.mark.parametrize("kind", ["pad", "voided"])
def test_change_columns_reused_and_results_independent_of_the_cache(kind, monkeypatch):
    """Faults on the same DOFs with other severities share the healthy unit-column solves
    (one ChangeColumns per DOF set, kept on the healthy structure); a re-analysis gives
    bit-identical Ritz frequencies, damping ratios, modal rows and static responses with
    a warm cache and with a cold one (a sweep scenario's numbers must not depend on the
    scenarios its worker ran before). Reference for the physics: the full re-analysis
    (tolerance 1e-8 relative, as test_static_reuse_reanalysis_equals_full). A budget of
    0 bytes keeps only the newest set."""
    m, st, _ = small_case()
    make = (lambda s: fl.pad_fault(m, J, s)) if kind == "pad" else (lambda s: fl.voided_sleeper_fault(m, J, s))
    st.__dict__.pop("_change_columns", None)
    F, _, _ = _load(m, m.sleeper_x_m[J])
    rows = np.arange(0, st.n_dof, 11)

    def numbers(up):
        return (up.modal_omega(), up.zeta, up.modal_rows(rows), up.static_solve(F))

    warm_first = ra.reanalysis(st, make(0.4))
    numbers(warm_first)
    warm = ra.reanalysis(st, make(0.8))
    got = numbers(warm)
    assert warm.static.solver.columns is warm_first.static.solver.columns
    assert len(st.__dict__["_change_columns"]) == 1
    # a voided sleeper's grounded springs keep every column: the Woodbury solver reads the
    # shared block itself, which no re-analysis changes (equal to a fresh solve)
    cc = warm.static.solver.columns
    assert (warm.static.solver.Z is cc.Z) == (kind == "voided")
    assert np.array_equal(cc.Z, ra.ChangeColumns(st, cc.loc).Z)
    st.__dict__.pop("_change_columns")
    cold = numbers(ra.reanalysis(st, make(0.8)))
    for a, b in zip(got, cold):
        assert np.array_equal(a, b)
    u_full = ra.full_reanalysis(st, make(0.8)).static_solve(F)
    assert np.abs(got[3] - u_full).max() < 1e-8 * np.abs(u_full).max()
    monkeypatch.setattr(ra, "CHANGE_COLUMNS_BUDGET_BYTES", 0)
    ra.reanalysis(st, fl.loose_fastening_fault(m, J, 0.5)).static
    assert len(st.__dict__["_change_columns"]) == 1
