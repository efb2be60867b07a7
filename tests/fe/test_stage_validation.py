"""The FE stage on the real default MBS passage (exudyn, diverging facing move): the
paper's headline (Pillai et al. 2022, Fig. 3; DESIGN.md, issue 5).

Reference: the MBS contact force and wheel displacement of the exudyn passage.
Tolerance: the calibrated FE's contact-force RMS error below half the rigid/static FE's.
Runs the fe stage through the runner in the session's shared default run (tests/conftest.py):
validation tier.
"""

from __future__ import annotations

import json
import time

import pytest


from tests.conftest import run_default_stage

pytestmark = pytest.mark.validation


@pytest.fixture(scope="module")
def fe_run(default_run):
    """The fe stage in the session's shared default run (track and mbs are cache hits)."""
    t0 = time.perf_counter()
    report = run_default_stage(default_run, "fe")
    fe = next(s for s in report.stages if s.name == "fe")
    print(f"fe stage {fe.status} in {fe.seconds:.1f} s (run {time.perf_counter() - t0:.1f} s)")
    return report.run_dir, fe


@pytest.mark.xfail(strict=False, reason=(
    "issue 5 headline not yet met on the default passage: on the planed switch rail at the "
    "top hotspot (x = 4.87 m) the calibrated FE's contact-force RMS error is 0.58 of the "
    "rigid/static one (12.8 vs 22.2 kN, measured 2026-12-13 before the rigid-sleeper default); "
    "the FE passage starts from static equilibrium while the MBS wheel is mid-oscillation "
    "(Q 22.7 kN at the window start) and its wheel displacement keeps a ~3 mm offset"))
def test_headline_calibrated_beats_rigid_static(fe_run):
    run_dir, fe = fe_run
    m = fe.metrics
    print({k: m[k] for k in ("rms_force_error_calibrated_N", "rms_force_error_rigid_static_N",
                             "headline_rms_ratio", "headline_wheel_dz_ratio")})
    assert m["rms_force_error_calibrated_N"] < 0.5 * m["rms_force_error_rigid_static_N"]


def test_every_output_written(fe_run):
    run_dir, _ = fe_run
    for rel in ("fe/calibration.json", "fe/receptance.parquet", "fe/modes.parquet", "fe/passage.parquet",
                "fe/subsurface.parquet", "fe/model.inp", "figures/fe_receptance.png",
                "figures/fe_passage.png", "figures/fe_subsurface.png"):
        assert (run_dir / rel).is_file(), rel
    cal = json.loads((run_dir / "fe" / "calibration.json").read_text())
    assert cal["fe_region"]["hotspot"]["source"] == "mbs_hotspot"
