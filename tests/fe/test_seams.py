"""The FE package's seams: what enters from MBS, the config memo, the calibration record.

References: the import statements of pipeline/fe read with ``ast`` (FE takes nothing of
pipeline.mbs; fe.track_model does not import fe.calibration); content hashing (equal
config sections give one memo entry, a changed section another); the model's damping
C = β K_pad + C_ballast + C_ends (+ an explicit change) against its full modal
projection Φᵀ C Φ (tolerance 1e-10 of the largest entry: the same sums in another
order); fe/calibration.json's key order of the record before the redesign.
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pipeline.config import load_config
from pipeline.fe import reference
from pipeline.fe.memo import ConfigMemo, config_digest
from pipeline.fe.track_model import PAD_DAMPING_DECLARED, PAD_DAMPING_ETA, DampingChange
from pipeline.track import build_turnout
from pipeline.track.model import route_reference_omegas
from tests.fe.test_track_model import coarse_model

FE = Path(__file__).resolve().parents[2] / "pipeline" / "fe"

#: Top-level keys of the model part of fe/calibration.json, in order (the record the
#: build wrote as a dict before the typed Calibration).
RECORD_KEYS = ["eta", "pad_beta_s", "pad_zeta_at_omega_pad", "reference_full_track_resonance_hz",
               "reference_rail_on_pad_resonance_hz", "omega_pad_rad_per_s", "omega_track_rad_per_s",
               "rail_seat_stiffness_N_per_m", "railpad", "baseplate_pad", "seat_calibration", "series_pads",
               "sleepers", "rail_ends", "mesh", "modes_max_frequency_hz", "sleeper_model", "sleeper_young_Pa",
               "centre_x_m", "hotspot_rail", "route", "pad_damping"]


def _imported_modules(path: Path) -> set[str]:
    """Every module an ``import`` statement of ``path`` names (function bodies included)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def test_fe_takes_nothing_from_mbs_by_import():
    """What MBS hands to FE travels in the MBS stage's value: no FE module imports
    pipeline.mbs; fe.track_model and fe.calibration do not import each other both ways."""
    bad = {p.name: sorted(m for m in _imported_modules(p) if m == "pipeline.mbs" or m.startswith("pipeline.mbs."))
           for p in FE.glob("*.py")}
    assert not {k: v for k, v in bad.items() if v}
    assert not any(m.startswith("pipeline.fe.calibration") for m in _imported_modules(FE / "track_model.py"))


def test_config_digest_is_keyed_by_the_sections_content():
    """Equal sections, equal digest whatever else differs; a changed value in a section
    changes it; the dotted sub-section is its own key."""
    a = load_config()
    b = load_config(overrides={"fe.n_bays": 6, "scenario.speed_mps": 10.0})
    c = load_config(overrides={"track.railpad.stiffness_N_per_m": 1.1 * a.track.railpad.stiffness_N_per_m})
    assert config_digest(a, ("track", "turnout.sleepers")) == config_digest(b, ("track", "turnout.sleepers"))
    assert config_digest(a, ("track",)) != config_digest(c, ("track",))
    assert config_digest(a, ("turnout.sleepers",)) == config_digest(c, ("turnout.sleepers",))
    assert config_digest(a, ("fe",)) != config_digest(b, ("fe",))


def test_config_memo_bounded_lru():
    """A hit returns the stored object without computing; the least recently used entry
    goes first when full."""
    memo, calls = ConfigMemo(maxsize=2), []
    make = lambda v: (lambda: calls.append(v) or v)        # noqa: E731
    assert memo.get("a", make(1)) == 1 and memo.get("a", make(9)) == 1 and calls == [1]
    memo.get("b", make(2))
    memo.get("a", make(9))          # a is now the most recent
    memo.get("c", make(3))          # drops b
    assert len(memo) == 2 and memo.get("b", make(4)) == 4 and calls == [1, 2, 3, 4]


def test_reference_memo_computes_once_per_track_content(monkeypatch):
    """The plain-line reference is computed once for configs whose track and sleeper
    sections are equal (the typed config, no JSON round trip), again for another
    railpad, and callers get copies."""
    calls = []
    real = reference.reference_receptance
    monkeypatch.setattr(reference, "reference_receptance", lambda cfg: calls.append(1) or real(cfg))
    k = 0.97 * load_config().track.railpad.stiffness_N_per_m     # a track no other test memoises
    a = load_config(overrides={"track.railpad.stiffness_N_per_m": k})
    b = load_config(overrides={"track.railpad.stiffness_N_per_m": k, "fe.n_bays": 6, "mbs.time_step_s": 5e-4})
    ta = reference.reference_receptance_table(a)
    ta.loc[:, "receptance_abs_m_per_N"] = 0.0                    # a caller's change stays its own
    tb = reference.reference_receptance_table(b)
    assert len(calls) == 1 and np.all(tb.receptance_abs_m_per_N > 0)
    c = load_config(overrides={"track.railpad.stiffness_N_per_m": 1.5 * k})
    tc = reference.reference_receptance_table(c)
    assert len(calls) == 2 and not np.allclose(tc.receptance_abs_m_per_N, tb.receptance_abs_m_per_N, rtol=1e-3, atol=0)


def test_local_time_domain_reference_uses_the_given_omegas():
    """The viscous route-track reference needs the MBS track's ω (ValueError naming the
    argument without it); the track declares its dashpots and has no loss factor, so the
    table does not depend on them: the same ω and ω 20 % higher give the same table."""
    cfg = load_config()
    layout = build_turnout(cfg)
    x = layout.sleepers.x_m.to_numpy()
    j = int(np.argmin(np.abs(x + 15.0)))
    pts = (x[j], 0.5 * (x[j] + x[j + 1]))
    with pytest.raises(ValueError, match="omega_ref_rad_per_s"):
        reference.local_reference_receptance(cfg, layout, pts, 0, "viscous")
    w = route_reference_omegas(cfg, layout, cfg.scenario.route, cfg.mbs.elements_per_bay)
    assert set(w) == {"rail", "pad", "ballast"} and all(v > 0 for v in w.values())
    t1 = reference.local_reference_receptance(cfg, layout, pts, 0, "viscous", w)
    t2 = reference.local_reference_receptance(cfg, layout, pts, 0, "viscous", dict(w))
    t3 = reference.local_reference_receptance(cfg, layout, pts, 0, "viscous", {k: 1.2 * v for k, v in w.items()})
    sel = lambda t: t[(t.direction == "vertical") & (t.location == "sleeper")].sort_values("frequency_hz")
    np.testing.assert_array_equal(sel(t1).receptance_abs_m_per_N, sel(t2).receptance_abs_m_per_N)
    np.testing.assert_array_equal(sel(t3).receptance_abs_m_per_N, sel(t1).receptance_abs_m_per_N)


def test_calibration_record_keys_and_eta():
    """The typed record serialises to the record's keys in the record's order (no
    switch_rail key on plain line); with_eta changes η, β = η/ω_i and ζ = β ω_i / 2
    together (and says β came from η) and leaves the build's values alone."""
    m, _ = coarse_model()
    d = m.calibration.to_dict()
    assert list(d) == RECORD_KEYS
    assert list(d["railpad"])[:3] == ["stiffness_N_per_m", "thickness_m", "length_m"]
    assert list(d["seat_calibration"]["iterations"][0]) == ["scale", "k_N_per_m"]
    c = m.with_eta(0.3).calibration
    assert c.eta == 0.3 and c.pad_beta_s == pytest.approx(0.3 / c.omega_pad_rad_per_s, rel=1e-15)
    assert c.pad_zeta_at_omega_pad == pytest.approx(0.15, rel=1e-12)
    assert c.pad_damping == PAD_DAMPING_ETA and m.calibration.pad_damping == PAD_DAMPING_DECLARED
    assert dataclasses.replace(c, eta=m.calibration.eta, pad_beta_s=m.calibration.pad_beta_s,
                               pad_zeta_at_omega_pad=m.calibration.pad_zeta_at_omega_pad,
                               pad_damping=m.calibration.pad_damping) == m.calibration


def test_damping_is_composed_not_diffed():
    """C is the composition of the model's parts at its β, never set directly
    (dataclasses.replace(model, C=...) is refused); a change of C is an explicit record,
    and the modal damping matrix of both equals the full projection Φᵀ C Φ."""
    m, _ = coarse_model()
    basis = m.modal_basis(n_modes=24)
    phi = basis.modes
    with pytest.raises(ValueError, match="init=False"):
        dataclasses.replace(m, C=m.C)
    for model in (m, m.with_eta(0.8),
                  m.with_damping_change(DampingChange((0.3 * m.parts.C_ends).tocsr(), "test: ends +30 %"))):
        full = phi.T @ (model.C @ phi)
        np.testing.assert_allclose(model.modal_damping_matrix(basis), full, rtol=0, atol=1e-10 * np.abs(full).max())
    changed = m.with_damping_change(DampingChange((0.3 * m.parts.C_ends).tocsr(), "test"))
    assert changed.damping_change.description == "test" and m.damping_change is None
    assert abs((changed.C - m.C - 0.3 * m.parts.C_ends)).max() < 1e-9 * abs(m.C).max()
    assert changed.K is m.K and changed._cache is m._cache
