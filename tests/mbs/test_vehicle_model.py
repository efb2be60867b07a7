"""Verification of the exudyn vehicle model (pipeline.mbs.vehicle_model) with the
diagnostic linear wheel-rail law (pipeline.mbs.simple_contact).

Each test names its independent reference and tolerance.
"""
import dataclasses

import numpy as np
import pytest

exu = pytest.importorskip("exudyn")
from exudyn import rigidBodyUtilities as rbu  # noqa: E402

from pipeline.mbs.simple_contact import LinearWheelRail, klingel_wavelength_m  # noqa: E402
from pipeline.mbs.vehicle_model import (  # noqa: E402
    build_free_wheelset,
    build_vehicle_model,
    rotxyz_g,
    rotxyz_matrix,
)
from pipeline.vehicle import from_dict, manchester_passenger  # noqa: E402

G_MPS2 = 9.81


def _wheel_forces_over_time(model, law, result):
    """Per-wheel forces for every recorded step, from the recorded node states."""
    names = model.wheelset_names()
    q = np.stack([result.coordinates[n] for n in names], axis=1).reshape(-1, 6)
    v = np.stack([result.velocities[n] for n in names], axis=1).reshape(-1, 6)
    c = model.coupling
    ref = np.resize(c.ref[: c.nw, 0:3], (q.shape[0], 3))
    from pipeline.mbs.vehicle_model import (P_WHEELSET, WHEELSET_REF_ANGLES,
                                            WheelsetState)
    ang = WHEELSET_REF_ANGLES + q[:, 3:6]
    state = WheelsetState(0.0, ref + q[:, :3], rotxyz_matrix(ang) @ P_WHEELSET, v[:, :3],
                          np.einsum("nij,nj->ni", rotxyz_g(ang), v[:, 3:6]))
    out = law.wheel_forces(state)
    return {k: val.reshape(len(result.time_s), len(names), *val.shape[1:]) for k, val in out.items()}


def test_rotation_conventions_match_exudyn():
    """Reference: exudyn.rigidBodyUtilities RotXYZ2RotationMatrix and RotXYZ2G; tol 1e-13."""
    rng = np.random.default_rng(1)
    ang = rng.uniform(-1.2, 1.2, size=(6, 3))
    R = rotxyz_matrix(ang)
    G = rotxyz_g(ang)
    for i, a in enumerate(ang):
        assert np.allclose(R[i], rbu.RotXYZ2RotationMatrix(a), atol=1e-13)
        assert np.allclose(G[i], rbu.RotXYZ2G(a), atol=1e-13)


@pytest.fixture(scope="module")
def static_vehicle():
    v = manchester_passenger()
    law = LinearWheelRail()
    model = build_vehicle_model(v, law)
    stab = model.solve_static()
    return v, law, model, stab


def test_static_wheel_loads_sum_to_weight(static_vehicle):
    """Reference: vertical equilibrium, sum Q = (m_c + 2 m_b + 4 m_w) g within 0.1 %;
    symmetry: each Q = W/8 within 1 %."""
    v, law, model, stab = static_vehicle
    Q = law.wheel_forces(model.wheelset_state())["Q_N"]
    W = v.total_mass_kg * G_MPS2
    assert Q.shape == (4, 2)
    assert abs(Q.sum() / W - 1) < 1e-3
    assert np.max(np.abs(Q / (W / 8) - 1)) < 1e-2
    assert stab < 1e-3  # static stabiliser springs carry nothing (N)


def test_static_suspension_deflections(static_vehicle):
    """Reference: hand statics. Secondary per side: m_c g / 4 / k_z2; primary per
    axlebox: (m_c + 2 m_b) g / 8 / k_z1; wheel: (total) g / 8 / k_wheel; tol 1 %."""
    v, law, model, _ = static_vehicle
    d2 = np.array([model.mbs.GetObjectOutput(o, exu.OutputVariableType.DisplacementLocal)[2]
                   for o in model.secondary])
    d1 = np.array([model.mbs.GetObjectOutput(o, exu.OutputVariableType.DisplacementLocal)[2]
                   for o in model.primary])
    hand2 = v.carbody.mass_kg * G_MPS2 / 4 / v.secondary.k_z_N_per_m
    hand1 = (v.carbody.mass_kg + 2 * v.bogie.mass_kg) * G_MPS2 / 8 / v.primary.k_z_N_per_m
    assert d2.shape == (4,) and d1.shape == (8,)
    assert np.allclose(-d2, hand2, rtol=1e-2)   # carbody seat moves down relative to bogie
    assert np.allclose(d1, hand1, rtol=1e-2)    # axle moves up relative to bogie frame
    pen = law.wheel_forces(model.wheelset_state())["penetration_m"]
    assert np.allclose(pen, v.total_mass_kg * G_MPS2 / 8 / law.k_vertical_N_per_m, rtol=1e-2)


def test_straight_track_lateral_forces_small():
    """Reference: symmetry of a centred vehicle on straight level track: |Y| < 0.5 % of Q
    at every step of a 0.4 s run at 30 m/s from static equilibrium."""
    v = manchester_passenger()
    law = LinearWheelRail()
    model = build_vehicle_model(v, law, speed_mps=30.0)
    model.solve_static()
    res = model.simulate(0.4, 2e-3)
    wf = _wheel_forces_over_time(model, law, res)
    Q, Y = wf["Q_N"], wf["Fy_N"]
    assert np.all(Q > 0.9 * v.total_mass_kg * G_MPS2 / 8)
    assert np.max(np.abs(Y) / Q) < 5e-3
    # the callback was called once per force evaluation and once per Jacobian
    c = model.coupling
    assert c.callback_calls == c.force_calls + c.jacobian_calls
    assert res.coordinates["carbody"][-1, 0] == pytest.approx(30.0 * 0.4, rel=1e-3)


def _zero_crossings_x(x, y):
    s = np.sign(y)
    i = np.where(s[:-1] * s[1:] < 0)[0]
    return x[i] - y[i] * (x[i + 1] - x[i]) / (y[i + 1] - y[i])


def _free_wheelset_wavelength(law, speed_mps=5.0, t_end_s=3.6):
    v = manchester_passenger()
    y0 = 1e-3
    model = build_free_wheelset(v.wheelset, law.wheel_radius_m, law, speed_mps=speed_mps,
                                lateral_offset_m=y0,
                                wheelset_roll_rad=law.conicity * y0 / law.contact_semi_spacing_m)
    model.solve_static()
    res = model.simulate(t_end_s, 4e-3)
    q = res.coordinates["ws0"]
    xc = _zero_crossings_x(q[:, 0], q[:, 1])
    assert len(xc) >= 3
    return 2 * np.mean(np.diff(xc)), q


def test_free_wheelset_klingel_wavelength():
    """Reference: Klingel L = 2 pi sqrt(r0 e0 / lambda) (8.252 m for r0 0.46, e0 0.75,
    lambda 0.2); tolerance 5 % (brief), measured from zero crossings of y at 5 m/s with
    large creep coefficients (1e8 N), so inertia is negligible."""
    law = LinearWheelRail(conicity=0.2, f11_N=1e8, f22_N=1e8)
    L, q = _free_wheelset_wavelength(law)
    ref = klingel_wavelength_m(0.46, 0.75, 0.2)
    assert abs(L / ref - 1) < 0.05, (L, ref)
    assert np.max(np.abs(q[:, 1])) < 1.2e-3   # no growth in 2 wavelengths at low speed


def test_free_wheelset_wavelength_with_roll_rate_creepage():
    """Reference: with the roll-rate slip r0*phi' in the lateral creepage and
    phi = lambda*y/e0, pure rolling gives y'(1 + r0 lambda/e0) = V psi, hence
    L = 2 pi sqrt(r0 (e0 + r0 lambda) / lambda) (8.744 m); tolerance 1 %. Also checks the
    classic law differs from it (by ~6 %), so the flag is active."""
    law = LinearWheelRail(conicity=0.2, f11_N=1e8, f22_N=1e8, include_roll_rate=True)
    L, _ = _free_wheelset_wavelength(law)
    ref = 2 * np.pi * np.sqrt(0.46 * (0.75 + 0.46 * 0.2) / 0.2)
    assert abs(L / ref - 1) < 0.01, (L, ref)
    assert abs(L / klingel_wavelength_m(0.46, 0.75, 0.2) - 1) > 0.04


def test_carbody_bounce_and_pitch_frequencies():
    """Reference: carbody on the secondary springs with rigid bogies:
    f_bounce = sqrt(4 k_z2 / m_c) / 2 pi = 1.167 Hz, f_pitch = sqrt(4 k_z2 l^2 / I_yy) /
    2 pi = 1.413 Hz (l = bogie semi-spacing 9.5 m); tolerance 3 %. Primary and wheel
    springs are made 100x stiffer so the bogies act as rigid supports (series effect
    < 0.1 %); the frequencies come from exudyn's linearised (ComputeODE2Eigenvalues)
    analysis about the unstressed reference state (no preload, as the hand formula)."""
    base = manchester_passenger()
    stiff = from_dict({"primary": {"k_x_N_per_m": base.primary.k_x_N_per_m * 1e2,
                                   "k_y_N_per_m": base.primary.k_y_N_per_m * 1e2,
                                   "k_z_N_per_m": base.primary.k_z_N_per_m * 1e2}}, base=base)
    law = LinearWheelRail(k_vertical_N_per_m=1e11)
    model = build_vehicle_model(stiff, law)
    f_hz, modes = model.eigenfrequencies_hz()
    ic = model.coordinate_index("carbody")
    kz2, mc, Iyy = base.secondary.k_z_N_per_m, base.carbody.mass_kg, base.carbody.inertia_kgm2[1]
    l = base.geometry.bogie_semi_spacing_m
    f_b = np.sqrt(4 * kz2 / mc) / (2 * np.pi)
    f_p = np.sqrt(4 * kz2 * l ** 2 / Iyy) / (2 * np.pi)
    # mode whose carbody participation is mostly vertical / pitch (rotation about y)
    M = np.abs(modes)
    share_z = M[ic + 2] / np.linalg.norm(M, axis=0)
    share_p = M[ic + 4] / np.linalg.norm(M, axis=0)
    fb = f_hz[np.argmax(share_z)]
    fp = f_hz[np.argmax(share_p)]
    print(f"bounce {fb:.4f} Hz (hand {f_b:.4f}), pitch {fp:.4f} Hz (hand {f_p:.4f})")
    assert abs(fb / f_b - 1) < 0.03, (fb, f_b)
    assert abs(fp / f_p - 1) < 0.03, (fp, f_p)


def test_bump_stop_force_reaches_carbody():
    """Reference: BumpStopData.force at the relative lateral displacement; a 40 mm lateral
    carbody displacement loads each of the 2 stops: carbody y-force = 2 F(40 mm), bogies
    get the opposite, exactly (tol 1e-9 relative)."""
    v = manchester_passenger()
    model = build_vehicle_model(v, LinearWheelRail())
    c = model.coupling
    names = list(model.nodes)
    q = np.zeros(c.n_coords)
    q[6 * names.index("carbody") + 1] = 0.040
    f = c.force(None, 0.0, 0, q, np.zeros(c.n_coords)).reshape(-1, 6)
    fb = float(v.bump_stop.force(0.040))
    assert fb < 0
    assert f[names.index("carbody"), 1] == pytest.approx(2 * fb, rel=1e-9)
    for b in ("bogie0", "bogie1"):
        assert f[names.index(b), 1] == pytest.approx(-fb, rel=1e-9)
    assert abs(f[names.index("carbody"), 5]) < 1e-6 * abs(fb)   # no net yaw (symmetric)
    # inside the 25 mm clearance no force
    q[6 * names.index("carbody") + 1] = 0.020
    f = c.force(None, 0.0, 0, q, np.zeros(c.n_coords)).reshape(-1, 6)
    assert f[names.index("carbody"), 1] == 0.0


@pytest.mark.parametrize("kw, key", [({"speed_mps": -1.0}, "speed_mps"),
                                     ({"gravity_mps2": float("nan")}, "gravity_mps2"),
                                     ({"lateral_offset_m": 0.5}, "lateral_offset_m")])
def test_builder_rejects_bad_input(kw, key):
    with pytest.raises(ValueError, match=f"^{key}:"):
        build_vehicle_model(manchester_passenger(), LinearWheelRail(), **kw)


def test_simple_contact_rejects_bad_input():
    with pytest.raises(ValueError, match="^k_vertical_N_per_m:"):
        LinearWheelRail(k_vertical_N_per_m=0.0)
    with pytest.raises(ValueError, match="^conicity:"):
        klingel_wavelength_m(0.46, 0.75, 0.0)


@pytest.mark.parametrize("axle_load_N", [80e3, 150e3])
def test_configured_axle_load_reaches_the_wheels(axle_load_N):
    """``vehicle.axle_load_N``: the exudyn vehicle of the stage's vehicle_data in static
    equilibrium. Reference: vertical equilibrium, every wheelset's two wheel loads sum to
    the configured axle load within 0.5 % (fore-aft symmetric vehicle); bogies and
    wheelsets are the preset's, the carbody inertias scale with its mass (exact)."""
    from pipeline.config import load_config
    from pipeline.mbs.stage import vehicle_data

    cfg = load_config()
    cfg = dataclasses.replace(cfg, vehicle=dataclasses.replace(cfg.vehicle, axle_load_N=axle_load_N))
    v, base = vehicle_data(cfg), manchester_passenger()
    assert v.total_mass_kg * G_MPS2 / 4 == pytest.approx(axle_load_N, rel=1e-12)
    assert v.bogie == base.bogie and v.wheelset == base.wheelset and v.primary == base.primary
    scale = v.carbody.mass_kg / base.carbody.mass_kg
    assert np.allclose(v.carbody.inertia_kgm2, np.multiply(base.carbody.inertia_kgm2, scale), rtol=1e-12)
    law = LinearWheelRail()
    model = build_vehicle_model(v, law)
    model.solve_static()
    Q = law.wheel_forces(model.wheelset_state())["Q_N"]
    assert np.allclose(Q.sum(axis=1), axle_load_N, rtol=5e-3), Q.sum(axis=1)
