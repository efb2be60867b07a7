"""Reading a measured-slices CSV of a variable rail profile (switch or crossing panel)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.errors import ConfigError

__all__ = ["read_slice_table"]


def read_slice_table(path, key: str, columns: tuple[str, ...]) -> pd.DataFrame:
    """The ``columns`` of the CSV at ``path`` as floats (metres), checked for what every
    slices file needs: readable, the columns present, at least 2 rows, every value
    numeric and finite, ``s_m`` (the first column) strictly increasing. Raises
    ConfigError naming the config ``key`` and the file; the caller checks each column's
    own range."""
    try:
        table = pd.read_csv(path)
    except Exception as err:  # pandas raises many kinds; all mean an unreadable file
        raise ConfigError(key, f"cannot read {path}: {str(err).splitlines()[0]}") from None
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ConfigError(key, f"{path}: missing column(s) {', '.join(missing)}")
    table = table[list(columns)].apply(pd.to_numeric, errors="coerce").astype(float)
    if len(table) < 2:
        raise ConfigError(key, f"{path}: needs at least 2 slices (rows), got {len(table)}")
    if not np.all(np.isfinite(table.to_numpy())):
        raise ConfigError(key, f"{path}: non-numeric or missing values")
    if np.any(np.diff(table.s_m.to_numpy()) <= 0):
        raise ConfigError(key, f"{path}: s_m must increase strictly")
    return table
