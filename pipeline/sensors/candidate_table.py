"""The candidate-sensor table: its columns, kinds, faces, directions and default costs,
and the checks of a table or a user CSV (``sensors.candidates_csv``).

A candidate is one channel: a quarter-bridge strain gauge (point, direction, gauge
length), a wheel-load shear bridge, or an accelerometer (point, axis). Table columns
(:data:`CANDIDATE_COLUMNS`, ``sensors/candidates.parquet``):

``sensor_id`` unique id ([A-Za-z0-9_.-]+, also the signal column name); ``kind``
(:data:`CANDIDATE_KINDS`); ``x_m`` position along the track; ``rail`` rail index;
``rail_label`` ("stock", "switch", ...); ``face`` (:data:`FACES`); ``y_m`` lateral
coordinate in the track frame (rail centre line + offset in the section);
``rail_centre_y_m`` the lateral coordinate of that rail part's centre line at x (NaN
when unknown, e.g. a user CSV without it); ``z_m``
height above the rail foot's bottom face (the section frame of
:mod:`pipeline.track.section`; the sleeper top is below 0); ``direction`` label
(:data:`DIRECTIONS`) and its unit vector ``dir_x, dir_y, dir_z``;
``gauge_length_m`` (0 for accelerometers); ``cost`` in relative units.

Costs (relative units; installed quarter-bridge gauge = 1): estimates, not quotes.

The candidates themselves are generated over the track and the FE model by
:mod:`pipeline.sensors.candidates`; this module imports neither, so that the checks of
a config's input files (:mod:`pipeline.preflight`) read a candidates CSV without the FE
package.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["CANDIDATE_COLUMNS", "CANDIDATE_KINDS", "FACES", "DIRECTIONS", "DEFAULT_COSTS",
           "validate_candidates", "load_candidates_csv"]

CANDIDATE_KINDS = ("strain_gauge", "shear_bridge", "accelerometer")
FACES = ("foot_bottom", "foot_top_gauge", "foot_top_field", "web_gauge", "web_field",
         "web_both", "head_side_gauge", "head_side_field", "sleeper_top")
_S = np.sqrt(0.5)
DIRECTIONS = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
              "xz+45": (_S, 0.0, _S), "xz-45": (_S, 0.0, -_S), "pm45": (_S, 0.0, _S)}
DEFAULT_COSTS = {"strain_gauge": 1.0, "shear_bridge": 5.0, "accelerometer": 3.0}
CANDIDATE_COLUMNS = ("sensor_id", "kind", "x_m", "rail", "rail_label", "face", "y_m", "rail_centre_y_m",
                     "z_m", "direction", "dir_x", "dir_y", "dir_z", "gauge_length_m", "cost",
                     "shear_bridge_spacing_m")
_ID_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")


def validate_candidates(frame: pd.DataFrame, n_rails: int | None = None,
                        x_range_m: tuple[float, float] | None = None) -> pd.DataFrame:
    """Check a candidate table and complete derived columns; returns a clean copy.

    Missing ``dir_x/dir_y/dir_z`` are filled from ``direction``; a missing
    ``rail_centre_y_m`` with NaN (not known); missing ``cost`` from
    :data:`DEFAULT_COSTS`; missing ``rail_label`` with ``rail{r}``; missing
    ``shear_bridge_spacing_m`` with 0.2 m for shear bridges. Raises ValueError naming
    the column, row and value of the first problem.
    """
    df = frame.copy()
    required = ("sensor_id", "kind", "x_m", "rail", "face", "y_m", "z_m", "direction")
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise ValueError(f"candidates: missing columns {missing}; need {list(required)}")
    if len(df) == 0:
        raise ValueError("candidates: the table has no rows")

    def bad(col, mask, what):
        if np.any(mask):
            i = int(np.flatnonzero(np.asarray(mask))[0])
            raise ValueError(f"candidates: column {col!r} row {i}: {what}, got {df[col].iloc[i]!r}")

    df["sensor_id"] = df["sensor_id"].astype(str)
    bad("sensor_id", ~df["sensor_id"].map(lambda s: bool(_ID_RE.match(s))), "must match [A-Za-z0-9_.-]+")
    bad("sensor_id", df["sensor_id"].duplicated(), "duplicate sensor id")
    bad("kind", ~df["kind"].isin(CANDIDATE_KINDS), f"must be one of {CANDIDATE_KINDS}")
    bad("face", ~df["face"].isin(FACES), f"must be one of {FACES}")
    bad("direction", ~df["direction"].isin(list(DIRECTIONS)), f"must be one of {list(DIRECTIONS)}")
    for col in ("x_m", "y_m", "z_m"):
        df[col] = pd.to_numeric(df[col], errors="coerce").astype(float)
        bad(col, ~np.isfinite(df[col].to_numpy()), "must be a finite number (m)")
    rail = pd.to_numeric(df["rail"], errors="coerce")
    bad("rail", rail.isna() | (rail < 0) | (rail != np.round(rail)), "must be an integer >= 0")
    df["rail"] = rail.astype(np.int64)
    if n_rails is not None:
        bad("rail", df["rail"] >= n_rails, f"must be < {n_rails} (rails in the model)")
    if x_range_m is not None:
        bad("x_m", (df["x_m"] < x_range_m[0]) | (df["x_m"] > x_range_m[1]),
            f"must lie in the FE region [{x_range_m[0]:g}, {x_range_m[1]:g}] m")
    if "rail_label" not in df.columns:
        df["rail_label"] = "rail" + df["rail"].astype(str)
    if "rail_centre_y_m" not in df.columns:
        df["rail_centre_y_m"] = np.nan
    df["rail_centre_y_m"] = pd.to_numeric(df["rail_centre_y_m"], errors="coerce").astype(float)
    bad("rail_centre_y_m", np.isinf(df["rail_centre_y_m"].to_numpy()), "must be a finite number (m) or empty")
    dirs = np.array([DIRECTIONS[d] for d in df["direction"]])
    for j, col in enumerate(("dir_x", "dir_y", "dir_z")):
        if col not in df.columns:
            df[col] = dirs[:, j]
        df[col] = pd.to_numeric(df[col], errors="coerce").astype(float)
    norm = np.linalg.norm(df[["dir_x", "dir_y", "dir_z"]].to_numpy(), axis=1)
    bad("dir_x", ~(np.abs(norm - 1) < 1e-6), "direction vector (dir_x, dir_y, dir_z) must have unit length")
    strain = df["kind"].isin(("strain_gauge", "shear_bridge")).to_numpy()
    if "gauge_length_m" not in df.columns:
        df["gauge_length_m"] = np.where(strain, 0.006, 0.0)
    df["gauge_length_m"] = pd.to_numeric(df["gauge_length_m"], errors="coerce").astype(float)
    gl = df["gauge_length_m"].to_numpy()
    bad("gauge_length_m", strain & ~(gl > 0), "must be > 0 (m) for strain gauges and shear bridges")
    bad("gauge_length_m", ~strain & ~(gl == 0), "must be 0 for accelerometers")
    bad("direction", (df["kind"] == "shear_bridge") & (df["direction"] != "pm45"), "shear bridges use direction 'pm45'")
    bad("direction", (df["kind"] == "accelerometer") & ~df["direction"].isin(("x", "y", "z")),
        "accelerometer axes are 'x', 'y' or 'z'")
    if "cost" not in df.columns:
        df["cost"] = df["kind"].map(DEFAULT_COSTS)
    df["cost"] = pd.to_numeric(df["cost"], errors="coerce").astype(float)
    bad("cost", ~(df["cost"].to_numpy() >= 0), "must be a number >= 0")
    if "shear_bridge_spacing_m" not in df.columns:
        df["shear_bridge_spacing_m"] = np.where(df["kind"] == "shear_bridge", 0.2, 0.0)
    sb = df["kind"].to_numpy() == "shear_bridge"
    bad("shear_bridge_spacing_m", sb & ~(df["shear_bridge_spacing_m"].to_numpy() > 0),
        "must be > 0 (m) for shear bridges")
    return df[list(CANDIDATE_COLUMNS)].reset_index(drop=True)


def load_candidates_csv(path: str | Path, n_rails: int | None = None,
                        x_range_m: tuple[float, float] | None = None) -> pd.DataFrame:
    """Read user candidates from CSV (columns of :data:`CANDIDATE_COLUMNS`; the derived
    ones optional) and validate them (:func:`validate_candidates`)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path: candidates CSV not found: {str(path)!r}")
    return validate_candidates(pd.read_csv(path, comment="#", skipinitialspace=True), n_rails, x_range_m)
