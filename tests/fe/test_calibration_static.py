"""The calibrated rail seat in the pad's own static test (pipeline.fe.calibration.seat_static_test).

Reference: the declared MBS rail-seat stiffness (railpad and baseplate pad in series,
track.rail_seat_stiffness_N_per_m, 300 MN/m by default) and the declared railpad
stiffness (600 MN/m); an EN 13146-9 style static test (secant between 20 and 95 kN on
the rail head, deflection at the rail foot). Tolerance 6 % for the seat: the test loads
the head and measures the foot, the calibration's sub-model loads the section and
measures its mean, and the two definitions differ by +1.8 % with the railpad meshed
101 mm wide and +4.5 % with the full 146 mm foot-bottom footprint (this coarse mesh,
measured after the rail section got nodes at the flat foot-bottom ends). The railpad alone is not
calibrated to its own 600 MN/m: the seat calibration scales both pads, and the
softening it corrects is the baseplate's bending (scripts/pad_calibration_study.py),
so the railpad alone comes out stiffer by the scale factor; the test pins that finding.
"""

from functools import lru_cache

import pytest

from pipeline.config import load_config
from pipeline.fe.calibration import seat_static_test
from pipeline.fe.track_model import build_track_fe
from pipeline.track import build_turnout

COARSE = {"fe.section_element_size_m": 0.03, "fe.length_element_min_m": 0.1,
          "fe.length_element_max_m": 0.15, "fe.far_rail_section_element_size_m": 0.04,
          "fe.n_bays": 4, "fe.substructure_element_size_m": 0.15, "fe.sleeper_layers": 1,
          "fe.centre": -15.0}


@lru_cache(maxsize=None)
def plain_model():
    cfg = load_config(overrides=COARSE)
    return build_track_fe(cfg, build_turnout(cfg), -15.0)


def test_calibrated_seat_reproduces_the_declared_rail_seat_stiffness():
    m = plain_model()
    st = seat_static_test(m)
    assert st["declared_N_per_m"] == pytest.approx(300e6)
    assert st["stiffness_N_per_m"] == pytest.approx(300e6, rel=0.06)
    assert st["deflection_per_kN_m"] == pytest.approx(1e3 / 300e6, rel=0.06)
    # linear: the deflection per kN is the same at both load levels
    assert st["deflection_m"][1] / st["deflection_m"][0] == pytest.approx(95 / 20, rel=1e-9)


def test_without_the_seat_calibration_the_seat_is_too_soft():
    """The uncalibrated seat (E = kL/A) fails the same test by ~27 % (219 MN/m)."""
    cfg = load_config(overrides={**COARSE, "fe.seat_calibration": False})
    m = build_track_fe(cfg, build_turnout(cfg), -15.0)
    st = seat_static_test(m)
    assert st["ratio"] < 0.8


def test_railpad_alone_is_stiffer_than_declared_by_the_scale_factor():
    m = plain_model()
    st = seat_static_test(m, parts=("railpad",))
    scale = m.calibration.seat_calibration.pad_modulus_scale
    assert st["declared_N_per_m"] == pytest.approx(600e6)
    # the railpad on a rigid base is its kL/A block (the rail foot barely bends): k = scale * 600 MN/m
    assert st["ratio"] == pytest.approx(scale, rel=0.01)


def test_bad_parts_are_refused():
    with pytest.raises(ValueError, match="parts"):
        seat_static_test(plain_model(), parts=("baseplate", "railpad"))
