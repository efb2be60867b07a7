"""The FE track model with 20-node serendipity hexahedra (build_track_fe(element_order=2)).

References: conservation of the per-sleeper ballast stiffness (equal division, now over
corner and mid-edge nodes); the seat calibration's target (the MBS rail-seat stiffness,
0.1 %); the exported C3D20 deck solved by CalculiX 2.20 (an independent FE code, SPOOLES
eigen-solver), first 20 natural frequencies within 1 % of pipeline.fe's.
"""

import shutil
import subprocess
from functools import lru_cache

import numpy as np
import pytest

from pipeline.config import load_config
from pipeline.fe.export_inp import read_ccx_frequencies_hz, write_inp
from pipeline.fe.modes import natural_frequencies_hz
from pipeline.fe.track_model import ELEMENT_ORDERS, QUALITY_LIMITS, build_track_fe
from pipeline.track import build_turnout
from tests.fe.test_track_model import CENTRE_X_M, COARSE

pytestmark = pytest.mark.validation


@lru_cache
def quadratic_model():
    cfg = load_config(overrides=COARSE)
    return build_track_fe(cfg, build_turnout(cfg), CENTRE_X_M, element_order=2), cfg


def test_quadratic_model_as_built():
    """20-node elements throughout; mesh quality within QUALITY_LIMITS; running-top sets
    sorted by x with their mid-edge nodes; ballast springs per sleeper add up to the MBS
    values (1e-12); the seat calibration reaches the MBS rail-seat stiffness (0.1 %)."""
    m, cfg = quadratic_model()
    assert m.mesh.elements.shape[1] == 20 and m.calibration.mesh.element == ELEMENT_ORDERS[2]
    q = m.calibration.mesh.quality
    assert q["min_detJ_gauss"] > 0 and q["min_scaled_jacobian"] >= QUALITY_LIMITS["min_scaled_jacobian"]
    X = m.mesh.nodes_m
    for r in (0, 1):
        top = m.node_sets[f"rail{r}_running_top"]
        assert np.all(np.diff(X[top, 0]) > 0)
        assert len(top) == 2 * len(m.rail_station_x_m[r]) - 1
    sums = m.ballast.groupby(["sleeper", "direction"]).k_N_per_m.sum()
    b = cfg.track.ballast
    np.testing.assert_allclose(sums.xs("vertical", level=1), 2 * b.stiffness_N_per_m, rtol=1e-12)
    it = m.calibration.seat_calibration.iterations
    assert it[-1].k_N_per_m == pytest.approx(cfg.track.rail_seat_stiffness_N_per_m(), rel=1e-3)


@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not on PATH: apt-get install calculix-ccx")
def test_calculix_c3d20_frequencies_match(tmp_path):
    """The exported deck (C3D20) in CalculiX: its first 20 natural frequencies within 1 %
    of pipeline.fe's on the same model (both use the full 3x3x3 rule: the same
    discrete model, so the agreement checks element, assembly and export; measured on
    the 48 093-DOF coarse model: max deviation 3e-7 relative, 41.3 to 152.6 Hz)."""
    m, _ = quadratic_model()
    write_inp(m, tmp_path / "m.inp", n_modes=20)
    assert "TYPE=C3D20," in (tmp_path / "m.inp").read_text()
    subprocess.run(["ccx", "m"], cwd=tmp_path, check=True, capture_output=True, timeout=1800)
    f_ccx = read_ccx_frequencies_hz(tmp_path / "m.dat")[:20]
    f = natural_frequencies_hz(m, 20)
    np.testing.assert_allclose(f_ccx, f, rtol=0.01)
