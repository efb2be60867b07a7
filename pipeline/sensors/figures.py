"""Figures of the sensors stage: candidate positions and example signals."""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

__all__ = ["plot_candidates", "plot_example_signals", "example_ids"]


def plot_candidates(candidates: pd.DataFrame, sleeper_x_m=None):
    """Figure: candidate positions in plan (x, y) and in the rail cross-section (y, z)."""
    fig = Figure(figsize=(11, 4.2))
    ax, bx = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    marks = {"strain_gauge": ("o", "tab:blue"), "shear_bridge": ("s", "tab:red"), "accelerometer": ("^", "tab:green")}
    if sleeper_x_m is not None:
        xs = np.asarray(sleeper_x_m)
        xs = xs[(xs >= candidates.x_m.min() - 0.6) & (xs <= candidates.x_m.max() + 0.6)]
        for x in xs:
            ax.axvspan(x - 0.125, x + 0.125, color="0.9", zorder=0)
    for kind, (m, c) in marks.items():
        sel = candidates[candidates.kind == kind]
        ax.scatter(sel.x_m, sel.y_m, marker=m, c=c, s=14, label=f"{kind} ({len(sel)})")
        r0 = sel[sel.rail == 0]
        bx.scatter(r0.y_m - r0.y_m.where(r0.face != "sleeper_top", np.nan).median(), r0.z_m, marker=m, c=c, s=24)
    ax.set(xlabel="x along track (m)", ylabel="y lateral (m)", title="Candidate sensors (plan; sleepers grey)")
    ax.legend(fontsize=7, loc="upper right")
    bx.set(xlabel="y from rail 0 centre (m)", ylabel="z above foot bottom (m)", title="Rail 0 cross-section positions",
           aspect="equal")
    fig.tight_layout()
    return fig


def plot_example_signals(groups_by_scenario: dict, sensor_ids: Sequence[str]):
    """Figure: the given sensors' signals in every scenario (one panel per sensor)."""
    fig = Figure(figsize=(11, 2.6 * len(sensor_ids)))
    for i, sid in enumerate(sensor_ids):
        ax = fig.add_subplot(len(sensor_ids), 1, i + 1)
        for scen, groups in groups_by_scenario.items():
            for g in groups:
                if sid in g.sensor_ids:
                    j = g.sensor_ids.index(sid)
                    ax.plot(g.time_s, g.values[j], lw=0.7, label=scen)
                    ax.set_ylabel(f"{sid}\n[{g.units[j]}]", fontsize=7)
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=6, ncol=3)
    fig.axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def example_ids(candidates: pd.DataFrame, centre_x_m: float) -> list:
    out = []
    for kind, face in (("strain_gauge", "foot_bottom"), ("shear_bridge", "web_both"), ("accelerometer", "sleeper_top")):
        sel = candidates[(candidates.kind == kind) & (candidates.face == face) & (candidates.rail == 0)]
        if len(sel):
            out.append(sel.sensor_id.iloc[int(np.argmin(np.abs(sel.x_m - centre_x_m)))])
    return out
