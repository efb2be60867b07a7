"""Mesh convergence of the receptance at the default hotspot (issue 21 point 1).

Unit part (default tier): Richardson's observed order and extrapolation against a sequence
of known order (closed form). Validation part (``-m validation``): the three-mesh study of
scripts/fe_mesh_convergence.py at x = 4.874 m (coarse = default x 1.25, default, fine =
default / 1.25; 8-node elements; the default pad damping), vertical and lateral, 10-1000 Hz.
"""

import numpy as np
import pytest

from pipeline.config import load_config
from pipeline.fe.convergence import convergence_table, hotspot_receptance, mesh_overrides, richardson
from pipeline.track import build_turnout


def test_richardson_recovers_order_and_limit():
    """h(s) = 2 + 0.3 s^1.7 at s = 1, 1/1.25, 1/1.25^2: p = 1.7 and H_ext = 2 (1e-10); an
    oscillating or diverging sequence gives no order; the mesh family divides all four sizes by r^level."""
    r = 1.25
    h = [2 + 0.3 * (1 / r ** k) ** 1.7 for k in range(3)]
    p, ext = richardson(h, r)
    assert p == pytest.approx(1.7, rel=1e-10) and ext == pytest.approx(2.0, rel=1e-10)
    assert all(np.isnan(v) for v in richardson([1.0, 1.2, 1.1], r))   # oscillating
    assert all(np.isnan(v) for v in richardson([1.0, 1.1, 1.3], r))   # diverging (p < 0)
    rows = convergence_table(np.array(h)[:, None, None] * np.ones((3, 1, 2)), r)
    assert len(rows) == 2 and rows[0][4][-1] == pytest.approx(100 * (h[2] / 2 - 1), rel=1e-9)
    o = mesh_overrides("default", r, 1)
    assert o["fe.section_element_size_m"] == pytest.approx(0.025 / r)
    assert o["fe.length_element_max_m"] == pytest.approx(0.20 / r)
    with pytest.raises(ValueError, match="ratio"):
        mesh_overrides("default", 1.0, 1)


#: scripts/fe_mesh_convergence.py --order 1 --base default --ratio 1.25 --start -1 (x = 4.874 m)
STUDY_FREQ_HZ = np.array([10.0, 20.0, 50.0, 100.0, 200.0, 300.0, 500.0, 700.0, 1000.0])


@pytest.mark.validation
def test_hotspot_receptance_three_meshes():
    """The three-mesh study at the default hotspot (x = 4.874 m, switch panel; coarse =
    default sizes x 1.25, default, fine = default / 1.25; 43 926 / 47 508 / 62 271 DOF).
    Reference: the finest mesh (the sequence is not in the asymptotic range: the default-fine
    difference exceeds the coarse-default one at every frequency, so there is no positive
    observed order and no Richardson extrapolation, pipeline.fe.convergence.richardson).

    What holds (measured 2026-12-21): the default mesh within 5 % of the finest, vertical
    over 10-500 Hz (worst -4.6 % at 500 Hz), lateral over 10-100 Hz (worst -2.5 % at 100 Hz).
    What does not (issue 21's done-when, 5 % over 10-1000 Hz both directions, NOT met):
    vertical -11.9 % at 700 Hz and +30.4 % at 1 kHz; lateral -15 % at 200 Hz, +17 % at
    300 Hz, +91 % at 500 Hz, -73 % at 700 Hz, +274 % at 1 kHz (resonances moving between
    meshes). The coarse and default meshes agree within 0.7 % vertically to 300 Hz.
    Against one 20-node mesh (q-coarse sizes, 148 008 DOF, `--order 2 --base q-coarse
    --levels 1`) the default mesh is within 2.2 % vertically to 500 Hz and 0.5 % laterally
    to 100 Hz, then -15 % / +55 % vertically at 700 Hz / 1 kHz and -18 % to +120 % laterally
    at 200-700 Hz; the fine 8-node mesh is nearer it vertically (-4 % / +19 %)."""
    H, dof = [], []
    for level in (-1, 0, 1):
        cfg = load_config(overrides=mesh_overrides("default", 1.25, level))
        m, h = hotspot_receptance(cfg, build_turnout(cfg), 4.874, STUDY_FREQ_HZ)
        H.append(h)
        dof.append(m.n_dof)
    H = np.array(H)
    assert dof[0] < dof[1] < dof[2]
    err = H[1] / H[2] - 1                                  # default against the finest
    v, lat = STUDY_FREQ_HZ <= 500.0, STUDY_FREQ_HZ <= 100.0
    assert np.all(np.abs(err[v, 0]) <= 0.05)
    assert np.all(np.abs(err[lat, 1]) <= 0.05)
    assert np.all(np.abs(H[0, STUDY_FREQ_HZ <= 300.0, 0] / H[1, STUDY_FREQ_HZ <= 300.0, 0] - 1) <= 0.01)
