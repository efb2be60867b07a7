"""The switch panel's switch rail as its own beam in the MBS track.

Over the switch panel the closed switch rail and the stock rail of its side are two
beams (:class:`pipeline.track.dynamics.SwitchRailSpec`): the stock rail is the route
track's rail of that side, the switch rail a third beam from its tip (the first rail
node at or after the toe) to the heel, where it joins that rail (from the heel on the
closure rail the switch rail continues into).

Section along the switch rail: the FE model's switch-rail body
(:func:`pipeline.track.switch_rail_section.switch_rail_outline`: the planed 60E1 head over a
60E1 web and a 20 mm foot, 134 mm high) at the layout's switch slices, so that the MBS
reference at the FE hotspot is the same rail. Toe-side of the smallest head width
that body is defined for, the head is clamped to that width, as the FE model's "stub"
is (its bending carried across the start of the running surface). A, I_vertical and
I_lateral are the outline's (Green's theorem, :func:`pipeline.track.section.polygon_properties`);
the Saint-Venant torsion constant J is scaled from 60E1's tabulated 209.2 cm^4 by the
compact-section estimate J ~ A^4 / I_p (Saint-Venant's approximation
J = A^4 / (4 pi^2 I_p) for solid sections; Roark's Formulas for Stress and Strain,
7th ed., Table 10.7 note), i.e. J = 209.2 cm^4 (A^4 / I_p) / (A^4 / I_p)_60E1.

Seats: at each sleeper of the panel the stock rail and the switch rail stand on their
shares of the railpad layer, on one baseplate (slide chair), on the baseplate pad.
The share under the switch rail is its foot width over both rails' foot widths
(100 / 250 mm = 0.4): with both rails pressed down together the seat is the plain
rail seat (railpad in series with baseplate pad, the MBS rail-seat stiffness); a load
on one rail alone meets its share of the railpad and the shared baseplate pad. The
lateral pads split the same way; the dashpots follow each layer's declared c/k.
Real switch rails slide on steel chairs without a pad; the share rule gives the
switch rail the stiffness the FE model's chair pad is calibrated to.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.config.schema import Config
from pipeline.track.dynamics import SwitchRailSpec
from pipeline.track import switch_rail_section as srs
from pipeline.track.section import polygon_properties, rail_section
from pipeline.track.turnout import TurnoutLayout, switch_side

__all__ = ["switch_rail_sections", "switch_rail_spec", "closed_switch_rail_index", "switch_share",
           "seat_flexibility_m_per_N", "SWITCH_FOOT_WIDTH_M", "TORSION_60E1_M4"]

#: EN 13674-1 torsion constant of 60E1 (m^4), as :func:`pipeline.track.model.rail_beam`.
TORSION_60E1_M4 = 209.2e-8


#: Width of the FE switch-rail body's foot (m): FOOT_GAUGE_M + FOOT_FIELD_M of
#: :mod:`pipeline.track.switch_rail_section` (checked equal by tests/track/test_switch_panel.py).
SWITCH_FOOT_WIDTH_M = 0.100


def closed_switch_rail_index(layout: TurnoutLayout, route: str) -> int:
    """Track rail index (0 left, +y; 1 right) on whose side the closed switch rail lies.

    The diverging route's switch rail is on the outer side of the turn, the through
    route's on the other; a right-hand turnout turns right (the rule of the MBS contact
    tables, :func:`pipeline.mbs.wheel_rail.build_contact_tables`, and of the FE model,
    :func:`pipeline.fe.track_model.switch_side_rail`)."""
    if route not in ("through", "diverging"):
        raise ValueError(f"route must be 'through' or 'diverging', got {route!r}")
    return 0 if switch_side(layout.hand, route) > 0 else 1


def switch_share(config: Config) -> float:
    """Share of the railpad layer under the switch rail at a switch-panel seat: its foot
    width over both rails' (module docstring), -."""
    stock_foot = rail_section(config.track.rail).foot_width_m
    return SWITCH_FOOT_WIDTH_M / (SWITCH_FOOT_WIDTH_M + stock_foot)


def seat_flexibility_m_per_N(config: Config) -> np.ndarray:
    """Static flexibility (2 x 2, m/N) of one switch-panel seat on a held sleeper, for
    vertical loads on (stock rail, switch rail): each rail on its share of the railpad
    (k1 = (1 - a) k_rp, k2 = a k_rp) over the shared baseplate pad k_b, i.e.
    F = [[1/k1 + 1/k_b, 1/k_b], [1/k_b, 1/k2 + 1/k_b]] (springs in series; the rail
    not loaded rides on the baseplate). The FE model's slide-chair seats are calibrated
    to its diagonal (:func:`pipeline.fe.track_model.calibrate_track_fe`)."""
    a, kp, kb = switch_share(config), config.track.railpad.stiffness_N_per_m, config.track.baseplate_pad.stiffness_N_per_m
    k1, k2 = (1 - a) * kp, a * kp
    return np.array([[1 / k1 + 1 / kb, 1 / kb], [1 / kb, 1 / k2 + 1 / kb]])


def switch_rail_sections(slices: pd.DataFrame) -> pd.DataFrame:
    """Beam section properties of the switch rail at each switch slice.

    Parameters
    ----------
    slices : DataFrame
        :attr:`TurnoutLayout.switch_slices` (s_m, head_width_m, height_below_stock_m).

    Returns
    -------
    DataFrame
        s_m, head_width_used_m (clamped to the FE body's minimum), area_m2,
        I_vertical_m4, I_lateral_m4 (centroidal, about the horizontal and vertical axes)
        and torsion_constant_m4 (scaled from 60E1, module docstring).
    """
    geo = srs.switch_geometry()
    w_min = srs.min_head_width_m(geo)
    w = np.maximum(slices.head_width_m.to_numpy(float), w_min)
    dz = np.clip(slices.height_below_stock_m.to_numpy(float), 0.0, 0.5 * srs.HEAD_DEPTH_M - 1e-4)
    props = [polygon_properties(srs.switch_rail_outline(wi, dzi, geo)) for wi, dzi in zip(w, dz)]
    area = np.array([p["area_m2"] for p in props])
    iv = np.array([p["iy_m4"] for p in props])
    il = np.array([p["iz_m4"] for p in props])
    ref = rail_section("60E1")
    ratio = (area**4 / (iv + il)) / (ref.area_m2**4 / (ref.iy_m4 + ref.iz_m4))
    return pd.DataFrame({"s_m": slices.s_m.to_numpy(float), "head_width_used_m": w, "area_m2": area,
                         "I_vertical_m4": iv, "I_lateral_m4": il,
                         "torsion_constant_m4": TORSION_60E1_M4 * ratio})


def switch_rail_spec(config: Config, layout: TurnoutLayout, route: str) -> SwitchRailSpec:
    """The switch rail of ``route`` as a beam of the route track (x = the route's arc
    length s, as :func:`pipeline.track.model.route_track_model`), on shared seats
    (module docstring). Stiffnesses and dashpots from ``config.track``."""
    sl = layout.switch_slices
    r = layout.routes[layout.routes.route == route]
    s_of_x = lambda x: np.interp(x, r.x_m, r.s_m)  # noqa: E731
    sec = switch_rail_sections(sl)
    s_sec = s_of_x(sl.x_m.to_numpy(float))
    t = config.track
    rp, bpp = t.railpad, t.baseplate_pad
    tau_rp = rp.damping_N_s_per_m / rp.stiffness_N_per_m
    tau_bpp = bpp.damping_N_s_per_m / bpp.stiffness_N_per_m
    stock_foot = rail_section(t.rail).foot_width_m
    return SwitchRailSpec(
        rail=closed_switch_rail_index(layout, route),
        x_toe_m=float(s_sec[0]), x_heel_m=float(s_sec[-1]),
        section_x_m=s_sec, area_m2=sec.area_m2.to_numpy(), I_vertical_m4=sec.I_vertical_m4.to_numpy(),
        I_lateral_m4=sec.I_lateral_m4.to_numpy(), torsion_constant_m4=sec.torsion_constant_m4.to_numpy(),
        switch_share=switch_share(config),
        railpad_vertical_N_per_m=rp.stiffness_N_per_m,
        railpad_vertical_damping_N_s_per_m=rp.damping_N_s_per_m,
        railpad_lateral_N_per_m=rp.lateral_stiffness_N_per_m,
        railpad_lateral_damping_N_s_per_m=tau_rp * rp.lateral_stiffness_N_per_m,
        baseplate_pad_vertical_N_per_m=bpp.stiffness_N_per_m,
        baseplate_pad_vertical_damping_N_s_per_m=bpp.damping_N_s_per_m,
        baseplate_pad_lateral_N_per_m=bpp.lateral_stiffness_N_per_m,
        baseplate_pad_lateral_damping_N_s_per_m=tau_bpp * bpp.lateral_stiffness_N_per_m,
        stock_foot_width_m=stock_foot, switch_foot_width_m=SWITCH_FOOT_WIDTH_M)
