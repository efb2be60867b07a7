"""Wheel profile states of a traffic population: S1002 new and parametric hollow-worn.

Hollow wear is the tread worn concave around the running band, leaving a "false flange"
on the field side (Sawley, K. & Wu, H., 2005, "The formation of hollow-worn wheels and
their effect on wheel/rail interaction", Wear 258, 1179-1186: hollow depths of 1-4 mm
in North American freight service; AAR condemns at 3 mm). Here the worn profile is the
new S1002 with material of depth ``h w(y)`` removed, ``w(y) = cos^2(pi (y - y_c) / (2 a))``
for ``|y - y_c| < a`` (zero elsewhere): centred on the running band ``y_c`` (m, from the
taping line, + towards the field), half width ``a``. In the profile frame (z up, r =
r0 - z) removing material raises z, so ``z_worn = z_new + h w(y)``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pipeline.contact.profiles import Profile, s1002

__all__ = ["hollow_worn", "wheel_profile", "HOLLOW_HALF_WIDTH_M", "HOLLOW_CENTRE_M"]

#: Half width (m) of the hollow: the S1002 running band on 60E1 1:40 spans about
#: +-20 mm about the taping line; a 35 mm half width reaches the false flange's rise.
HOLLOW_HALF_WIDTH_M = 0.035
#: Centre of the hollow (m from the taping line, towards the field side).
HOLLOW_CENTRE_M = 0.005


def hollow_worn(depth_m: float, base: Profile | None = None, half_width_m: float = HOLLOW_HALF_WIDTH_M,
                centre_m: float = HOLLOW_CENTRE_M) -> Profile:
    """The wheel profile ``base`` (default S1002) hollow-worn by ``depth_m`` (m, >= 0).

    Module docstring for the shape and its source; ``depth_m = 0`` returns ``base``.
    Raises ValueError for a negative, non-finite or > 5 mm depth (beyond any condemning
    limit) or a non-positive half width.
    """
    base = s1002() if base is None else base
    if not (np.isfinite(depth_m) and 0.0 <= depth_m <= 0.005):
        raise ValueError(f"hollow depth must be in [0, 0.005] m, got {depth_m!r}")
    if not half_width_m > 0:
        raise ValueError(f"half_width_m must be > 0, got {half_width_m!r}")
    if depth_m == 0.0:
        return base
    u = (np.asarray(base.y_m) - centre_m) / half_width_m
    w = np.where(np.abs(u) < 1.0, np.cos(0.5 * np.pi * u) ** 2, 0.0)
    return dataclasses.replace(base, z_m=np.asarray(base.z_m) + depth_m * w,
                               name=f"{base.name} hollow-worn {depth_m * 1e3:.2f} mm")


def wheel_profile(hollow_depth_m: float) -> Profile:
    """The population's wheel profile of a hollow depth (m): S1002 new at 0."""
    return hollow_worn(float(hollow_depth_m))
