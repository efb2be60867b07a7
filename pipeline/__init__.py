"""snc-pipeline: synthetic sensor data and sensor placement for railway switches and crossings.

Stages (README.md, docs/): track description -> MBS passage (exudyn) ->
calibrated FE around the damage hotspots -> virtual sensors and faults -> sensor
placement ranking. SI units throughout.
"""

__version__ = "0.1.0"
