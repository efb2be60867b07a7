"""The pipeline's stages in dependency order."""

from __future__ import annotations

from pipeline.runner.stage import Stage

__all__ = ["pipeline_stages", "DEFAULT_TARGETS"]

#: Stages `snc run` computes without --only/--all: the whole pipeline, from the turnout
#: and the MBS passage to the sensor ranking (about 7 min cold on a quiet 2-core
#: machine: MBS 176 s, FE model and passage 198 s, sensors 26 s; cached afterwards).
#: The FE model (``fe_model``) is keyed on the region's position, not on the MBS
#: passage, so a traffic change recomputes ``mbs`` and ``fe_passage`` but not the model.
#: ``population`` runs the traffic and fault populations over that model (short MBS
#: passages on Dask, pipeline.population) and ``placement`` ranks on them.
DEFAULT_TARGETS = ("track", "mbs", "fe_model", "fe_passage", "sensors", "population", "placement")


def pipeline_stages() -> dict[str, Stage]:
    """Name -> Stage for every stage of `snc run`, upstream before downstream.

    The stage modules are imported here, not at module top: they import
    :mod:`pipeline.runner.stage`, whose package (``pipeline.runner``) imports this
    module, so a top-level import would be a cycle.
    """
    from pipeline.fe.model_stage import FE_MODEL_STAGE
    from pipeline.fe.passage_stage import FE_PASSAGE_STAGE
    from pipeline.mbs.stage import MBS_STAGE
    from pipeline.placement.stage import PLACEMENT_POPULATION_STAGE
    from pipeline.population.stage import POPULATION_STAGE
    from pipeline.sensors.stage import SENSORS_STAGE
    from pipeline.track.stage import TRACK_STAGE

    stages = [TRACK_STAGE, MBS_STAGE, FE_MODEL_STAGE, FE_PASSAGE_STAGE, SENSORS_STAGE,
              POPULATION_STAGE, PLACEMENT_POPULATION_STAGE]
    return {s.name: s for s in stages}
