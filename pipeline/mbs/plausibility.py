"""Physical plausibility of an MBS passage, checked before the mbs stage returns.

A passage that breaks one of these is not a result but a failed stage
(:class:`ImplausiblePassage`, exit status 1 naming the stage and the reason):

- **Derailment**: a wheelset's lateral displacement from the route centre line beyond
  :func:`derailment_shift_m`, the shift at which a centred wheel's flange tip reaches the
  crown of the rail head (S1002 wheel, the config's rail section and inclination, gauge
  and flange-back distance: pipeline.contact.profiles). Beyond it the flange has climbed
  onto the rail head and nothing keeps the wheel on the rail; on the default track it is
  65 mm (the default passage's largest |y| is 11 mm, in the switch panel).
- **Absurd contact forces**: a wheel-rail |Q| or |Y| above :data:`FORCE_FACTOR` times the
  largest static wheel load. Impact loads at a crossing nose reach 3 to 5 times the static
  load; the default passage's largest Q is 3.8 times it (209.6 kN on 54.5 kN).
- **Energy blow-up**: the vehicle coasts (no drive), so its translational kinetic energy
  less the work of gravity cannot grow beyond its initial value, nor can the track's
  energy exceed that initial kinetic energy. :data:`ENERGY_MARGIN` allows for the
  wheelsets' spin energy (about 4 % of the total on the default vehicle) turning into
  translation. A non-finite energy is a blow-up too.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.contact.profiles import rail_profile, rail_offset_m, s1002, wheel_offset_m

__all__ = ["ImplausiblePassage", "FORCE_FACTOR", "ENERGY_MARGIN", "derailment_shift_m",
           "check_passage"]

#: Largest wheel-rail force (|Q| or |Y|) a passage may show, in static wheel loads.
FORCE_FACTOR = 10.0
#: Relative growth of the energy bounds allowed (the wheelsets' spin energy, ~4 %).
ENERGY_MARGIN = 0.10


class ImplausiblePassage(RuntimeError):
    """The MBS passage left the range where its results mean anything (derailment,
    absurd forces, energy blow-up); the message says which and where."""


def derailment_shift_m(rail: str = "60E1", inclination: float = 1 / 40, gauge_m: float = 1.435,
                       flange_back_m: float = 1.360) -> float:
    """Lateral wheelset shift (m) at which a wheel's flange tip reaches the rail crown.

    Track frame: the wheel's tread datum at ``wheel_offset_m(flange_back_m)`` from the
    track centre, the rail profile's origin at ``rail_offset_m(rail, gauge_m)``; the
    flange tip is the wheel profile's lowest point, the crown the canted rail's highest.
    """
    wheel, head = s1002(), rail_profile(rail, inclination)
    tip_y = wheel_offset_m(flange_back_m) + float(wheel.y_m[np.argmin(wheel.z_m)])
    crown_y = rail_offset_m(head, gauge_m) + float(head.y_m[np.argmax(head.z_m)])
    return crown_y - tip_y


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def check_passage(wheelsets: pd.DataFrame, wheel_rail: pd.DataFrame,
                  static_wheel_loads_N: np.ndarray, energy: dict, *,
                  shift_limit_m: float) -> None:
    """Raise :class:`ImplausiblePassage` if the passage derails, shows absurd contact
    forces or blows up in energy (module docstring); return None otherwise.

    ``wheelsets``: columns wheelset, time_s, x_m (route arc length), y_m (lateral from
    the route centre line); ``wheel_rail``: wheelset, time_s, x_m, Q_N, Y_N;
    ``static_wheel_loads_N``: (n_ws, 2); ``energy``: time series vehicle_translational_
    kinetic_J, gravity_work_J, track_energy_J (J); ``shift_limit_m``: the derailment
    bound (:func:`derailment_shift_m`).
    """
    y = wheelsets["y_m"].to_numpy(float)
    bad = ~np.isfinite(y) | (np.abs(y) > shift_limit_m)
    if bad.any():
        i = _first(bad)
        row = wheelsets.iloc[i]
        raise ImplausiblePassage(
            f"wheelset {int(row.wheelset)} left the rail at x = {row.x_m:.1f} m, t = "
            f"{row.time_s:.3f} s (|y| = {abs(row.y_m):.3g} m > {shift_limit_m:.3f} m: its "
            f"flange tip past the rail crown)")
    static = float(np.max(np.abs(static_wheel_loads_N)))
    limit = FORCE_FACTOR * static
    for col, name in (("Q_N", "vertical"), ("Y_N", "lateral")):
        f = wheel_rail[col].to_numpy(float)
        bad = ~np.isfinite(f) | (np.abs(f) > limit)
        if bad.any():
            i = _first(bad)
            row = wheel_rail.iloc[i]
            raise ImplausiblePassage(
                f"{name} wheel-rail force {col[0]} = {row[col] / 1e3:.4g} kN on wheelset "
                f"{int(row.wheelset)} at x = {row.x_m:.1f} m, t = {row.time_s:.3f} s exceeds "
                f"{FORCE_FACTOR:g} static wheel loads ({limit / 1e3:.0f} kN)")
    kinetic = np.asarray(energy["vehicle_translational_kinetic_J"], float)
    gravity = np.asarray(energy["gravity_work_J"], float)
    track = np.asarray(energy["track_energy_J"], float)
    t = np.asarray(energy["time_s"], float)
    e0 = float(kinetic[0])
    for values, what, bound in ((kinetic - gravity, "vehicle kinetic energy less gravity work",
                                 (1 + ENERGY_MARGIN) * e0),
                                (track, "track energy", (1 + ENERGY_MARGIN) * e0
                                 + max(float(np.max(gravity)), 0.0))):
        bad = ~np.isfinite(values) | (values > bound)
        if bad.any():
            i = _first(bad)
            raise ImplausiblePassage(
                f"energy blow-up: {what} {values[i]:.4g} J at t = {t[i]:.3f} s exceeds "
                f"{bound:.4g} J (the vehicle's initial kinetic energy {e0:.4g} J, "
                f"+{100 * ENERGY_MARGIN:.0f} %)")
