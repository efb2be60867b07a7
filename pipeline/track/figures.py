"""Figures of the track stage: turnout plan view and switch-rail slices."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from pipeline.track.section import rail_section
from pipeline.track.turnout import RAIL_HEAD_HALF_WIDTH_M, TurnoutLayout, switch_side

__all__ = ["rail_lines", "part_rail_line", "plan_lateral_m", "plot_turnout_layout"]


def rail_lines(layout: TurnoutLayout) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Rail centre lines in plan (x, y in m) of both routes: ``<route>_<left|right>``."""
    offset = layout.gauge_m / 2 + RAIL_HEAD_HALF_WIDTH_M
    lines = {}
    for route, rows in layout.routes.groupby("route", sort=True):
        x, y, psi = rows.x_m.to_numpy(), rows.y_m.to_numpy(), rows.heading_rad.to_numpy()
        nx, ny = -np.sin(psi), np.cos(psi)
        lines[f"{route}_left"] = (x + offset * nx, y + offset * ny)
        lines[f"{route}_right"] = (x - offset * nx, y - offset * ny)
    return lines


def part_rail_line(layout: TurnoutLayout, route: str, rail: int, rail_label: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Plan centre line (x, y in m, :func:`rail_lines`) of the physical rail that a rail
    part of a passage on ``route`` is: rail 0 the left (+y), 1 the right rail of the
    route, except the closed switch rail's side's ``rail_label == "stock"``, which is the
    OTHER route's rail on that side (the stock rail is the other route's running rail
    there: :func:`pipeline.track.turnout.stock_rail_offset_m`)."""
    if route not in ("through", "diverging"):
        raise ValueError(f"route: must be 'through' or 'diverging', got {route!r}")
    if rail not in (0, 1):
        raise ValueError(f"rail: must be 0 (left) or 1 (right), got {rail!r}")
    side = "left" if rail == 0 else "right"
    closed = 0 if switch_side(layout.hand, route) > 0 else 1
    if rail_label == "stock" and rail == closed:
        route = "diverging" if route == "through" else "through"
    return rail_lines(layout)[f"{route}_{side}"]


def plan_lateral_m(layout: TurnoutLayout, route: str, x_m, y_local_m, rail, rail_label,
                   rail_centre_y_m) -> np.ndarray:
    """Plan lateral position y (m) of points given in a route's local frame, that of the
    FE region (:mod:`pipeline.fe.track_model`: x the layout's x, y lateral from the
    route's centre line at that x, +y left, rails straight along x).

    A point on a rail part whose local centre line is ``rail_centre_y_m`` is drawn at the
    same offset from that physical rail's plan centre line (:func:`part_rail_line`) at
    its x, so that it sits on the rail a user instruments, also where the local frame
    simplifies the geometry (the route's curvature; the closed side's stock rail against
    the planed switch rail). Without a part centre (NaN) the point is placed at the
    route's centre line plus ``y_local_m``. Arrays broadcast; rail 0 left, 1 right."""
    x = np.atleast_1d(np.asarray(x_m, dtype=float))
    y = np.broadcast_to(np.asarray(y_local_m, dtype=float), x.shape)
    rails = np.broadcast_to(np.asarray(rail), x.shape)
    labels = np.broadcast_to(np.asarray(rail_label, dtype=object), x.shape)
    centre = np.broadcast_to(np.asarray(rail_centre_y_m, dtype=float), x.shape)
    r = layout.routes[layout.routes.route == route]
    if not len(r):
        raise ValueError(f"route: the layout has no route {route!r}")
    out = np.interp(x, r.x_m.to_numpy(), r.y_m.to_numpy()) + y
    for key in {(int(a), str(b)) for a, b in zip(rails, labels)}:
        m = (rails == key[0]) & (labels == key[1]) & np.isfinite(centre)
        if m.any():
            lx, ly = part_rail_line(layout, route, *key)
            out[m] = np.interp(x[m], lx, ly) + (y[m] - centre[m])
    return out


def _draw_plan(ax, layout: TurnoutLayout, lines: dict, x_lim: tuple[float, float]) -> None:
    s = layout.sleepers
    in_view = s[(s.x_m > x_lim[0] - 1) & (s.x_m < x_lim[1] + 1)]
    for row in in_view.itertuples():
        ax.add_patch(Rectangle((row.x_m - 0.125, row.y_min_m), 0.25, row.y_max_m - row.y_min_m,
                               facecolor="0.85", edgecolor="0.6", linewidth=0.4, zorder=1))
    colours = {"through": "tab:blue", "diverging": "tab:orange"}
    for name, (x, y) in lines.items():
        route = name.split("_")[0]
        ax.plot(x, y, color=colours[route], linewidth=1.2, zorder=2,
                label=f"{route} route rails" if name.endswith("left") else None)
    # Switch rails: the diverging route's rail on the straight stock rail's side and the
    # through route's rail on the curved stock rail's side, from toe to heel.
    sw_side = "left" if switch_side(layout.hand, "diverging") > 0 else "right"
    other = "right" if sw_side == "left" else "left"
    for name, label in ((f"diverging_{sw_side}", "curved switch rail"),
                        (f"through_{other}", "straight switch rail")):
        x, y = lines[name]
        m = (x >= layout.toe_x_m) & (x <= layout.heel_x_m)
        ax.plot(x[m], y[m], color="tab:red" if "curved" in label else "tab:purple",
                linewidth=2.4, zorder=3, label=label)
    y_all = np.concatenate([y[(x >= x_lim[0]) & (x <= x_lim[1])] for x, y in lines.values()])
    for x0, text in ((layout.toe_x_m, "switch toe"), (layout.heel_x_m, "heel"),
                     (layout.crossing_nose_x_m, f"crossing nose 1:{layout.crossing_ratio:.2f}")):
        ax.axvline(x0, color="k", linestyle=":", linewidth=0.8, zorder=0)
        ax.annotate(text, (x0, y_all.max() + 0.9), fontsize=7, ha="center")
    ax.set_xlim(*x_lim)
    ax.set_ylim(y_all.min() - 1.2, y_all.max() + 1.4)
    ax.set_xlabel("x along the through route (m)")
    ax.set_ylabel("y lateral (m)")


def plot_turnout_layout(layout: TurnoutLayout) -> Figure:
    """Plan view of the turnout: sleepers/bearers, rails of both routes, switch rails,
    toe, heel and crossing nose; whole length (lateral scale exaggerated) and switch zoom."""
    lines = rail_lines(layout)
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, height_ratios=(1, 1.3))
    _draw_plan(ax1, layout, lines, (layout.x_start_m, layout.x_end_m))
    ax1.set_title(f"{layout.name} {layout.hand}-hand turnout, R = {layout.switch_radius_m:g} m: "
                  f"plan view ({len(layout.sleepers)} sleepers and bearers; lateral scale "
                  "exaggerated)", fontsize=9)
    ax1.legend(loc="lower left", fontsize=7, ncol=4)
    _draw_plan(ax2, layout, lines, (-2.0, layout.heel_x_m + 2.0))
    ax2.set_title("switch panel", fontsize=9)
    return fig


def _head_outline(section, depth_m: float = 0.045) -> np.ndarray:
    """The rail head part of the section outline (top ``depth_m``), y centred, z from top."""
    out = section.outline_m
    top = out[:, 1].max()
    head = out[out[:, 1] >= top - depth_m]
    return np.column_stack([head[:, 0], head[:, 1] - top])


def plot_switch_slices(layout: TurnoutLayout, track, stations_m=(0.0, 1.0, 2.0, 3.0, 4.0, 6.0)) -> Figure:
    """Cross-sections of stock and switch rail heads at stations along the switch.

    Frame: y from the stock rail's head edge on the gauge side (switch rail at y < 0),
    z from the stock rail top; the switch rail head is shown planed to the slice's head
    width on the side facing the stock rail and lowered by its height below the stock rail.
    """

    section = rail_section(track.rail)
    head = _head_outline(section)
    half = section.head_width_m / 2
    slices = layout.switch_slices
    fig = Figure(figsize=(11, 4.6), layout="constrained")
    axes = fig.subplots(2, 3, sharex=True, sharey=True).ravel()
    for ax, s in zip(axes, stations_m):
        row = slices.iloc[int(np.argmin(np.abs(slices.s_m.to_numpy() - s)))]
        stock = head + [half, 0.0]
        # Planing removes the switch rail head beyond its width on the stock-rail side.
        sw = head.copy()
        sw[:, 0] = np.minimum(sw[:, 0], -half + row.head_width_m)
        sw = sw + [half - row.head_width_m, -row.height_below_stock_m]
        for poly, colour, label in ((stock, "tab:blue", "stock rail"),
                                    (sw, "tab:red", "switch rail")):
            ax.fill(poly[:, 0] * 1e3, poly[:, 1] * 1e3, color=colour, alpha=0.35, label=label)
            ax.plot(poly[:, 0] * 1e3, poly[:, 1] * 1e3, color=colour, linewidth=0.8)
        ax.set_title(f"s = {row.s_m:.2f} m from toe: head {row.head_width_m * 1e3:.0f} mm, "
                     f"{row.height_below_stock_m * 1e3:.1f} mm low", fontsize=8)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower left")
    for ax in axes[3:]:
        ax.set_xlabel("y from the stock rail gauge edge (mm)")
    for ax in axes[::3]:
        ax.set_ylabel("z from stock rail top (mm)")
    fig.suptitle(f"{layout.name}: switch rail planing along the switch "
                 f"({slices.source.iloc[0]} slices)", fontsize=10)
    return fig
