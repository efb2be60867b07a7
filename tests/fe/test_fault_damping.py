"""A structural fault never makes the FE track's damping negative (issue 23, point 4).

Reference: the model's damping is C = beta K_pad + C_ballast + C_ends with one pad beta,
calibration.pad_beta_s (pipeline.fe.track_model.TrackParts.damping); a fault changes a
pad element's stiffness by dK and its damping by beta_material dK
(pipeline.faults.structural). Both betas must be the same number, else a pad or fastening
loss removes more damping than the pad has: C + dC turns indefinite, a Ritz mode gets a
negative damping ratio and the re-analysed passage grows without bound (measured on the
s7-default model: a loose fastening of severity 0.8 at the 5.125 m bearer, zeta = -0.036
at 858 Hz, features 1e58). Tolerance: the smallest eigenvalue of C + dC on the fault's
DOFs >= -1e-9 of the largest (round-off).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.faults import structural as fl
from pipeline.fe.assembly import material_arrays
from tests.fe.test_switch_rail_fe import switch_model


@pytest.fixture(scope="module")
def model_other_eta():
    m, _, _ = switch_model(True)
    # another pad loss factor than the one the model was built with, as the eta study
    # chooses it (pipeline.fe.calibration.calibrated_track_fe)
    return m.with_eta(0.5 * m.eta)


def _chair_seats(m):
    return sorted(int(k[len("chair_pad_s"):]) for k in m.element_sets if k.startswith("chair_pad_s"))


def test_every_pad_material_carries_the_calibrated_beta(model_other_eta):
    m = model_other_eta
    _, _, _, beta = material_arrays(m.mesh, m.materials)
    damped = np.unique(beta[beta > 0])
    assert damped.size == 1
    assert damped[0] == pytest.approx(m.calibration.pad_beta_s, rel=1e-12)


def test_pad_and_fastening_losses_keep_the_damping_positive(model_other_eta):
    m = model_other_eta
    seat = _chair_seats(m)[0]
    sw_rail = int(m.switch_rail["rail"])
    changes = [fl.pad_fault(m, seat, 0.99, rail=sw_rail), fl.loose_fastening_fault(m, seat, 0.99, rail=sw_rail),
               fl.pad_fault(m, seat, 0.99, rail="switch"), fl.pad_fault(m, seat, 0.99, rail=1 - sw_rail)]
    for ch in changes:
        d = ch.dofs
        C = m.C.tocsr()[d][:, d].toarray() + ch.dC_N_s_per_m
        ev = np.linalg.eigvalsh(0.5 * (C + C.T))
        assert ev.min() >= -1e-9 * ev.max(), (ch.kind, ch.params, ev.min(), ev.max())
