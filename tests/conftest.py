"""Shared fixtures of the validation tier.

``default_run`` runs the default pipeline's track and mbs stages once per test session
into one run directory; the validation studies of later stages (fe, sensors, placement)
run their stage in the same directory, so the runner's content-hash cache serves the
MBS passage (minutes) instead of each study computing it again.
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def default_run(tmp_path_factory):
    """(run_dir, RunReport) of ``track`` + ``mbs`` on the default config (whole passage)."""
    from pipeline.config import load_config
    from pipeline.runner import pipeline_stages, run_stages
    run_dir = tmp_path_factory.mktemp("default_run")
    report = run_stages(load_config(), pipeline_stages(), run_dir, ["mbs"])
    return run_dir, report


def run_default_stage(default_run, target: str):
    """Run ``target`` (and what it needs) in the shared default run directory: upstream
    stages already computed there are cache hits. Returns the RunReport."""
    from pipeline.config import load_config
    from pipeline.runner import pipeline_stages, run_stages
    run_dir, _ = default_run
    return run_stages(load_config(), pipeline_stages(), run_dir, [target])


def default_stage_record(default_run, target: str):
    """:func:`run_default_stage`, timed and printed; (RunReport, the target's stage record)."""
    import time
    t0 = time.perf_counter()
    report = run_default_stage(default_run, target)
    st = next(s for s in report.stages if s.name == target)
    print(f"{target} stage {st.status} in {st.seconds:.1f} s (run {time.perf_counter() - t0:.1f} s)")
    return report, st


# Validation studies CI runs first when its time budget may not cover them all: the
# whole-passage MBS checks, then the FE stage on that passage (which reuses it), then
# the sensors stage on both, then the fault sweep on that MBS and FE.
_FIRST = ("tests/mbs/test_stage_validation.py", "tests/fe/test_stage_validation.py",
          "tests/sensors/test_stage_validation.py", "tests/sweep/test_real_sweep.py")
# ... and last, the longest (several sensors-stage runs on the FE model, ~5 min).
_LAST = ("tests/placement/test_stage.py::test_fe_pipeline_data_top_k_beats_random",)


def pytest_collection_modifyitems(session, config, items):
    """Order the collected tests: the modules in ``_FIRST`` first, the tests in ``_LAST``
    last, the rest between (stable)."""
    def rank(item):
        path = item.nodeid.split("::", 1)[0]
        if item.nodeid.split("[", 1)[0] in _LAST:
            return len(_FIRST) + 1
        return _FIRST.index(path) if path in _FIRST else len(_FIRST)
    items.sort(key=rank)
