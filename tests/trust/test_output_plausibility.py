"""Finiteness of the tables a stage returns (pipeline.runner.plausibility), checked by the
runner before anything is written.

References: the issue-18 contract (a non-finite value is a failed stage, exit 1, naming
the stage and the reason; nothing published); the default run's tables, whose only NaN
columns are the declared ones (receptance eta of the MBS rows, the place of faults without
one, the wheel-rail contact point of a wheel without contact).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.config import load_config
from pipeline.runner import StageError, run_stages
from pipeline.runner.plausibility import (NonFiniteOutput, check_tables_finite,
                                          declare_not_applicable, declare_open_ended,
                                          not_applicable_columns, open_ended_columns)
from pipeline.runner.stage import Stage, StageResult


def test_declared_columns_of_the_default_tables():
    """Every NaN column of the default run's tables is declared, with a reason."""
    import pipeline.mbs.stage  # noqa: F401  (declares the wheel-rail columns)

    assert set(not_applicable_columns("fe/receptance.parquet")) == {"eta"}
    assert set(not_applicable_columns("sensors/labels.parquet")) == {"location_m"}
    assert set(open_ended_columns("sensors/labels.parquet")) == {"end_s"}
    assert set(not_applicable_columns("placement/detection.parquet")) == {"fault_location_m"}
    assert set(not_applicable_columns("mbs/wheel_rail.parquet")) == {"y_contact_m", "rolling_radius_m"}
    assert not_applicable_columns("mbs/wheelsets.parquet") == {}


@pytest.mark.parametrize("column, values, words", [
    ("x", [1.0, np.nan], ["column 'x'", "1 NaN", "row 1", "not declared"]),
    ("x", [np.inf, 1.0], ["column 'x'", "infinite", "row 0"]),
    ("x", [1.0, -np.inf], ["infinite"]),
    ("label", ["a", None], ["column 'label'", "missing"]),
    ("z", np.array([1 + 1j, complex(0, np.inf)]), ["infinite"]),
    ("na", [1.0, np.nan], ["column 'na'"]),                 # declared elsewhere, not here
])
def test_undeclared_non_finite_values_fail(column, values, words):
    declare_not_applicable("other/t.parquet", {"na": "a test declaration"})
    with pytest.raises(NonFiniteOutput) as err:
        check_tables_finite("s", {"a/t.parquet": pd.DataFrame({column: values})})
    text = str(err.value)
    assert text.startswith("a/t.parquet (returned by stage 's')")
    for w in words:
        assert w in text, text


def test_declared_columns_pass_and_only_as_declared():
    """NaN in a not-applicable column and +inf in an open-ended one pass; -inf in an
    open-ended column and inf in a not-applicable one do not."""
    declare_not_applicable("decl/*.parquet", {"where_m": "no place"})
    declare_open_ended("decl/*.parquet", {"end_s": "to the end"})
    ok = pd.DataFrame({"where_m": [np.nan, 1.0], "end_s": [np.inf, 2.0], "n": [1, 2], "s": ["a", "b"]})
    check_tables_finite("s", {"decl/x.parquet": ok})
    for bad in (pd.DataFrame({"end_s": [-np.inf]}), pd.DataFrame({"where_m": [np.inf]}),
                pd.DataFrame({"end_s": [np.nan]})):
        with pytest.raises(NonFiniteOutput):
            check_tables_finite("s", {"decl/x.parquet": bad})
    with pytest.raises(ValueError, match="needs a reason"):
        declare_not_applicable("decl/*.parquet", {"y": " "})


def _nan_stage(inputs):
    return StageResult(tables={"nanny/table.parquet": pd.DataFrame({"q_N": [1.0, np.nan, 3.0]})},
                       documents={"nanny/doc.json": {"ok": True}}, value=1)


def test_runner_fails_the_stage_and_publishes_nothing(tmp_path):
    """A stage returning an undeclared NaN fails with its name and the column; none of
    its outputs (table or document) appears in the run directory or its cache."""
    stage = Stage("nanny", _nan_stage, ())
    with pytest.raises(StageError) as err:
        run_stages(load_config(), {"nanny": stage}, tmp_path / "run", ["nanny"])
    text = str(err.value)
    assert text.startswith("stage 'nanny' failed: NonFiniteOutput: nanny/table.parquet")
    assert "column 'q_N' has 1 NaN" in text and "\n" not in text
    assert not (tmp_path / "run" / "nanny").exists()
    assert not list((tmp_path / "run").rglob("table.parquet"))
