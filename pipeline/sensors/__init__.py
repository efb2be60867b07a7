"""pipeline.sensors: virtual sensor signal models (sensor faults: :mod:`pipeline.faults.sensor`).

Measurement geometry
    gauge_average, direction_strain, bridge_output, indicated_strain, shear_bridge_arms
Anti-alias filter and resampling
    design_antialias, resample
Noise, ADC, drift
    noise_psd, colored_noise, adc_codes, adc_convert, linear_drift
Sensor kinds and the chain
    SensorSpec, default_spec, sensor_chain, G0_MPS2
"""

from pipeline.sensors.models import (
    G0_MPS2,
    SensorSpec,
    adc_codes,
    adc_convert,
    bridge_output,
    colored_noise,
    default_spec,
    design_antialias,
    direction_strain,
    gauge_average,
    indicated_strain,
    linear_drift,
    noise_psd,
    resample,
    sensor_chain,
    shear_bridge_arms,
)

__all__ = [
    "G0_MPS2",
    "SensorSpec",
    "adc_codes",
    "adc_convert",
    "bridge_output",
    "colored_noise",
    "default_spec",
    "design_antialias",
    "direction_strain",
    "gauge_average",
    "indicated_strain",
    "linear_drift",
    "noise_psd",
    "resample",
    "sensor_chain",
    "shear_bridge_arms",
]
