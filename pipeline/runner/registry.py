"""The pipeline's stages in dependency order."""

from __future__ import annotations

from pipeline.runner.stage import Stage

__all__ = ["pipeline_stages", "DEFAULT_TARGETS"]

#: Stages `snc run` computes without --only/--all: the whole pipeline, from the turnout
#: and the MBS passage to the sensor ranking (about 7 min cold on a quiet 2-core
#: machine: MBS 176 s, FE 198 s, sensors 26 s; cached afterwards).
DEFAULT_TARGETS = ("track", "mbs", "fe", "sensors", "placement")


def pipeline_stages() -> dict[str, Stage]:
    """Name -> Stage for every stage of `snc run`, upstream before downstream."""
    from pipeline.fe.stage import FE_STAGE
    from pipeline.mbs.stage import MBS_STAGE
    from pipeline.placement.stage import PLACEMENT_STAGE
    from pipeline.sensors.stage import SENSORS_STAGE
    from pipeline.track.stage import TRACK_STAGE

    stages = [TRACK_STAGE, MBS_STAGE, FE_STAGE, SENSORS_STAGE, PLACEMENT_STAGE]
    return {s.name: s for s in stages}
