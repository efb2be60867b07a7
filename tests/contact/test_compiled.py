"""The compiled contact kernels (pipeline.contact.compiled) against their numpy references.

References: ContactTable.lookup (table interpolation and contact pairing),
pipeline.contact.creep.shen_hedrick_elkins, the Hertz law N = C_h w delta^1.5 with its
derivative by central differences, and np.interp. The kernels repeat the references'
arithmetic in the same order, so the tolerance is 1e-12 relative (measured: <= 4e-16).
"""

import numpy as np
import pytest

from pipeline.contact.compiled import (CREEP_SHE, FIELD_A1, FIELD_B1, FIELD_C11, FIELD_C22,
                                       FIELD_C23, FIELD_C_H, N_FIELD_INDICES, NORMAL_HERTZ,
                                       creep_forces, interp1, lookup_wheel, normal_contact,
                                       she_forces)
from pipeline.contact.creep import shen_hedrick_elkins
from pipeline.contact.geometry import FIELDS
from pipeline.contact.profiles import s1002
from pipeline.contact.tables import MAX_JUMP_M, ContactTable, contact_table, switch_stations

IY = FIELDS.index("y_rail_m")


def _compiled_lookup(table, y, s, side):
    """lookup_wheel for one wheel: (part, fields, weight, roll, axle)."""
    part_t, stack = table.sorted_entries()
    K, F = part_t.shape[-1], stack.shape[-1]
    p, v, g = np.empty(K, np.int64), np.empty((K, F)), np.empty(K)
    sp, sv, sg = np.empty((2, K), np.int64), np.empty((2, K, F)), np.empty((4, K))
    roll, axle = lookup_wheel(float(y), 0.0 if s is None else float(s), table.y_m, table.s_m,
                              table.roll_rad, table.axle_z_m, part_t, stack, side, s is not None,
                              IY, MAX_JUMP_M, p, v, g, sp, sv, sg)
    return p, v, g, roll, axle


def _assert_lookup_equal(table, y, s):
    """Every field of ContactTable.lookup at (y, s) equals lookup_wheel on both sides."""
    ref = table.lookup(np.atleast_1d(y), None if s is None else np.atleast_1d(s))
    names = table.field_names
    for side in (0, 1):
        p, v, g, roll, axle = _compiled_lookup(table, y, s, side)
        np.testing.assert_array_equal(p, ref["part"][0, side])
        np.testing.assert_allclose(g, ref["weight"][0, side], rtol=1e-12, atol=1e-15)
        for k, f in enumerate(names):
            np.testing.assert_allclose(v[:, k], ref[f][0, side], rtol=1e-12, atol=1e-15,
                                       equal_nan=True, err_msg=f)
        np.testing.assert_allclose([roll, axle], [ref["roll_rad"][0], ref["axle_z_m"][0]],
                                   rtol=1e-12, atol=1e-15)


def _random_table(rng, n_s, n_y=7, K=4):
    """A table of random contacts: parts 0/1/none, positions sometimes within the jump
    distance of a neighbour's and sometimes not, so that the blend pairs, fades in and
    fades out contacts and moves them between slots."""
    shape = (n_s, 2, n_y, K)
    part = rng.choice([-1, 0, 1], size=shape, p=[0.35, 0.4, 0.25])
    values = {}
    base = rng.uniform(-0.03, 0.03, size=(1, 2, 1, K))
    jitter = np.where(rng.random(shape) < 0.7, rng.normal(0, 5e-4, shape), rng.normal(0, 8e-3, shape))
    for f in FIELDS:
        values[f] = rng.normal(size=shape)
    values["y_rail_m"] = base + jitter
    values["rx_wheel_m"] = np.where(rng.random(shape) < 0.1, np.inf, values["rx_wheel_m"])
    for f in FIELDS:
        values[f] = np.where(part >= 0, values[f], np.nan)
    return ContactTable(y_m=np.linspace(-0.01, 0.01, n_y), s_m=np.linspace(0.0, 3.0, n_s),
                        roll_rad=rng.normal(size=(n_s, n_y)), axle_z_m=rng.normal(size=(n_s, n_y)),
                        part=part, values=values, r0_m=0.46,
                        extra={"c_extra": np.where(part >= 0, rng.normal(size=shape), np.nan)})


@pytest.mark.parametrize("n_s", [1, 3])
def test_lookup_matches_table_on_random_contacts(n_s):
    """Reference: ContactTable.lookup (numpy pairing and fast path) on tables whose
    neighbouring entries hold different, moved, vanishing and appearing contacts; 400
    random (y, s) including the table's ends and nodes."""
    rng = np.random.default_rng(3 + n_s)
    for _ in range(5):
        table = _random_table(rng, n_s)
        ys = np.concatenate([rng.uniform(-0.012, 0.012, 80), table.y_m[:3], [-0.02, 0.02]])
        for y in ys:
            s = None if n_s == 1 else float(rng.uniform(-0.5, 3.5))
            _assert_lookup_equal(table, float(y), s)


def test_lookup_matches_table_on_s1002_and_switch_stations():
    """Reference: ContactTable.lookup on the S1002 / 60E1 1:40 plain table and on three
    switch-panel stations (switch rail 10 to 40 mm wide): 200 lateral shifts each."""
    wheel = s1002()
    plain = contact_table(wheel, n_y=61, y_range_m=(-0.012, 0.012), gap_tol_m=2e-3)
    st = switch_stations([0.0, 2.0, 5.0], [0.01, 0.025, 0.04], [0.014, 0.006, 0.0])
    with np.errstate(invalid="ignore"):
        sw = contact_table(wheel, stations=st, n_y=61, y_range_m=(-0.012, 0.012), gap_tol_m=2e-3)
    rng = np.random.default_rng(0)
    for y in rng.uniform(-0.013, 0.013, 200):
        _assert_lookup_equal(plain, float(y), None)
        _assert_lookup_equal(sw, float(y), float(rng.uniform(-0.2, 5.2)))
    assert (sw.part == 1).any()     # the switch rail carries contacts


def test_interp1_matches_numpy():
    """Reference: np.interp, including the ends, the nodes and NaN."""
    rng = np.random.default_rng(1)
    xp = np.sort(rng.uniform(-3, 3, 40))
    fp = rng.normal(size=40)
    x = np.concatenate([rng.uniform(-4, 4, 500), xp, [np.nan, -np.inf, np.inf]])
    got = np.array([interp1(float(v), xp, fp) for v in x])
    np.testing.assert_array_equal(got, np.interp(x, xp, fp))


def test_she_forces_match_creep_module():
    """Reference: pipeline.contact.creep.shen_hedrick_elkins (Kalker coefficients from
    the same module), unsaturated to fully saturated creepages, 1e-12 relative."""
    from pipeline.contact.kalker import kalker_coefficients
    rng = np.random.default_rng(2)
    n = 300
    N = rng.uniform(1e3, 1e5, n)
    a, b = rng.uniform(2e-3, 8e-3, n), rng.uniform(2e-3, 8e-3, n)
    xi_x, xi_y = rng.normal(0, 3e-3, n), rng.normal(0, 3e-3, n)
    spin = rng.normal(0, 0.5, n)
    G, nu, mu = 81e9, 0.3, 0.3
    fx, fy = shen_hedrick_elkins(N, a, b, xi_x, xi_y, spin, G, nu, mu)
    c11, c22, c23 = kalker_coefficients(a / b, nu)
    fidx = np.zeros(N_FIELD_INDICES, np.int64)
    fidx[[FIELD_C11, FIELD_C22, FIELD_C23]] = [0, 1, 2]
    for i in range(n):
        got = she_forces(N[i], a[i], b[i], xi_x[i], xi_y[i], spin[i], c11[i], c22[i], c23[i], G, mu)
        via = creep_forces(CREEP_SHE, N[i], a[i], b[i], xi_x[i], xi_y[i], spin[i],
                           np.array([c11[i], c22[i], c23[i]]), fidx, G, mu)
        np.testing.assert_allclose(got, [fx[i], fy[i]], rtol=1e-12, atol=1e-9)
        assert got == via
    assert np.any(np.hypot(fx, fy) > 0.99 * mu * N) and np.any(np.hypot(fx, fy) < 0.5 * mu * N)


def test_hertz_normal_contact():
    """Reference: N = C_h w delta^1.5, a, b = (a_1N, b_1N) N^(1/3) (Johnson 1985, ch. 4) and
    the stiffness dN/ddelta by central differences (h = 1e-9 m, 1e-6 relative)."""
    fidx = np.zeros(N_FIELD_INDICES, np.int64)
    fidx[[FIELD_C_H, FIELD_A1, FIELD_B1]] = [0, 1, 2]
    fields = np.array([1.1e11, 2.3e-4, 1.7e-4])
    for delta in (1e-6, 3e-5, 1.2e-4):
        for w in (1.0, 0.35):
            N, a, b, k = normal_contact(NORMAL_HERTZ, delta, w, fields, fidx)
            assert N == pytest.approx(1.1e11 * w * delta ** 1.5, rel=1e-14)
            assert (a, b) == pytest.approx((2.3e-4 * N ** (1 / 3), 1.7e-4 * N ** (1 / 3)), rel=1e-14)
            h = 1e-9
            fd = (normal_contact(NORMAL_HERTZ, delta + h, w, fields, fidx)[0]
                  - normal_contact(NORMAL_HERTZ, delta - h, w, fields, fidx)[0]) / (2 * h)
            assert k == pytest.approx(fd, rel=1e-6)
    assert np.isnan(normal_contact(99, 1e-5, 1.0, fields, fidx)[0])   # unknown method
