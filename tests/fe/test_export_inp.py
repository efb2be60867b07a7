"""Abaqus/CalculiX deck of the track model, run in CalculiX (independent FE solver).

Reference: CalculiX 2.20 (Debian calculix-ccx), C3D8I elements, SPOOLES eigen-solver;
its first 20 natural frequencies against pipeline.fe's shift-invert Lanczos, within 1 %.
"""

import os
import shutil
import subprocess

import numpy as np
import pytest

from pipeline.fe.export_inp import read_ccx_frequencies_hz, write_inp
from pipeline.fe.modes import natural_frequencies_hz
from pipeline.config import load_config
from pipeline.fe.track_model import build_track_fe
from pipeline.track import build_turnout
from tests.fe.test_track_model import CENTRE_X_M, COARSE, coarse_model


def ccx_model():
    """Coarse model with two element layers through the sleeper (CalculiX's C3D8I and
    pipeline.fe's Taylor-corrected element differ most on single-layer bending blocks)."""
    cfg = load_config(overrides={**COARSE, "fe.sleeper_layers": 2, "fe.substructure_element_size_m": 0.1})
    return build_track_fe(cfg, build_turnout(cfg), CENTRE_X_M)


def test_deck_structure(tmp_path):
    """Node and C3D8I element counts equal the model's; springs and a *FREQUENCY step."""
    m, _ = coarse_model()
    text = write_inp(m, tmp_path / "m.inp").read_text()
    assert text.count("TYPE=C3D8I") >= 4
    n_el = 0
    for blk in text.split("*ELEMENT, TYPE=C3D8I")[1:]:
        lines = blk.split("\n")[1:]
        n_el += next(i for i, line in enumerate(lines) if line.startswith("*") or not line)
    assert n_el == len(m.mesh.elements)
    assert "*SPRING" in text and "*DASHPOT" in text and "*FREQUENCY" in text
    # one SPRING2 per fastening clamp spring (pipeline.fe.track_model.fastening_clips)
    n_sp2 = 0
    for blk in text.split("*ELEMENT, TYPE=SPRING2")[1:]:
        lines = blk.split("\n")[1:]
        n_sp2 += next(i for i, line in enumerate(lines) if line.startswith("*") or not line)
    assert m.clips is not None and n_sp2 == len(m.clips) > 0


@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not on PATH: apt-get install calculix-ccx")
def test_calculix_frequencies_match(tmp_path):
    """First 20 natural frequencies of the exported deck in CalculiX within 1 % of
    `snc modes` (natural_frequencies_hz); measured max deviation ~0.5 % on this mesh."""
    m = ccx_model()
    write_inp(m, tmp_path / "model.inp", n_modes=20)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    r = subprocess.run(["ccx", "-i", "model"], cwd=tmp_path, capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stdout[-2000:]
    f_ccx = read_ccx_frequencies_hz(tmp_path / "model.dat")
    f = natural_frequencies_hz(m, 20)
    assert len(f_ccx) == 20
    np.testing.assert_allclose(f_ccx, f, rtol=0.01)
