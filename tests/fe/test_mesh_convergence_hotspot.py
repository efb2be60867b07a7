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
    oscillating sequence gives no order; the mesh family divides all four sizes by r^level."""
    r = 1.25
    h = [2 + 0.3 * (1 / r ** k) ** 1.7 for k in range(3)]
    p, ext = richardson(h, r)
    assert p == pytest.approx(1.7, rel=1e-10) and ext == pytest.approx(2.0, rel=1e-10)
    assert all(np.isnan(v) for v in richardson([1.0, 1.2, 1.1], r))
    rows = convergence_table(np.array(h)[:, None, None] * np.ones((3, 1, 2)), r)
    assert len(rows) == 2 and rows[0][4][-1] == pytest.approx(100 * (h[2] / 2 - 1), rel=1e-9)
    o = mesh_overrides("default", r, 1)
    assert o["fe.section_element_size_m"] == pytest.approx(0.025 / r)
    assert o["fe.length_element_max_m"] == pytest.approx(0.20 / r)
    with pytest.raises(ValueError, match="ratio"):
        mesh_overrides("default", 1.0, 1)
