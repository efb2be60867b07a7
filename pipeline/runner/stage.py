"""Stage definitions: what a stage reads, what it returns.

A stage is a plain function ``func(inputs: StageInputs) -> StageResult``. It never opens
files of other stages: the runner hands it the upstream results and writes what it
returns (tables as Parquet, JSON documents, figures as PNG) under the run directory.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import pandas as pd

from pipeline.config.schema import Config

__all__ = ["Stage", "StageInputs", "StageResult", "StageError"]


class StageError(RuntimeError):
    """A stage failed; ``stage`` names it."""

    def __init__(self, stage: str, cause: BaseException):
        self.stage = stage
        self.cause = cause
        super().__init__(f"stage '{stage}' failed: {type(cause).__name__}: {cause}")


@dataclass(frozen=True)
class StageInputs:
    """What a stage function receives.

    config: the whole validated config (a stage reads only the sections it declares);
    upstream: upstream stage name -> that stage's ``StageResult.value``;
    seed: this stage's own seed, derived from the master seed, the scenario and the stage;
    scenario_id: the scenario key (``"default"`` for a single run);
    output_dir: where the stage may stream large outputs itself (Parquet partitions, MCAP
    logs), laid out relative to the run directory; it lies inside the stage's temporary
    cache entry, so streamed files are published atomically with the stage's other
    outputs, and discarded if the stage fails. None when called outside the runner.
    """

    config: Config
    upstream: dict[str, Any]
    seed: int
    scenario_id: str = "default"
    output_dir: Path | None = None


@dataclass
class StageResult:
    """What a stage returns; the runner writes it.

    tables: relative path (e.g. ``"track/sleepers.parquet"``) -> DataFrame;
    documents: relative path (``.json``) -> JSON-serialisable object;
    figures: relative path (``"figures/x.png"``) -> matplotlib Figure;
    value: the in-memory result handed to downstream stages (pickled in the cache);
    metrics: key figures recorded in the manifest.
    """

    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    documents: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    value: Any = None
    metrics: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Stage:
    """A registered stage: its name, function, config sections and upstream stages."""

    name: str
    func: Callable[[StageInputs], StageResult]
    config_sections: tuple[str, ...]
    upstream: tuple[str, ...] = ()
    uses_seed: bool | Callable[[Any], bool] = False
    description: str = ""

    def seeded(self, config: Any) -> bool:
        """Whether this stage draws from its own seed for ``config``.

        ``uses_seed`` is a bool, or a predicate of the config for a stage whose draws can
        all be pinned by config keys (the MBS irregularity, the sensor noise): only a
        seed the stage uses enters its cache hash, so scenarios that differ in their id
        alone share the entry (a sweep computes such a stage once).
        """
        return bool(self.uses_seed(config) if callable(self.uses_seed) else self.uses_seed)
