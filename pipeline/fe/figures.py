"""Figures of the FE stage: wheel passage (like Pillai et al. 2022, Fig. 3), η study,
subsurface stress under the wheel. The receptance figure (Fig. 2) is
:func:`pipeline.fe.receptance.plot_receptance`. Each returns a matplotlib Figure."""

from __future__ import annotations

import pandas as pd

__all__ = ["plot_passage", "plot_eta_study", "plot_subsurface"]

_STYLE = {"calibrated/mbs": dict(color="tab:blue", lw=1.3, label="FE, calibrated substructure, MBS-driven wheel"),
          "rigid/static": dict(color="tab:red", lw=1.3, ls="--", label="FE, rigid substructure, static load"),
          "calibrated/mbs_primary_split": dict(color="tab:green", lw=0.9, ls=":",
                                               label="FE, calibrated, half the wheelset's primary force")}


def plot_passage(table: pd.DataFrame, summary: dict | None = None):
    """Vertical contact force and wheel displacement against the position along the
    route: MBS, FE calibrated/MBS-driven and FE rigid/static (fe/passage.parquet rows).

    Parameters
    ----------
    table : DataFrame
        Columns s_m, variant, Q_N, Q_mbs_N, wheel_dz_m, wheel_dz_mbs_m.
    summary : dict, optional
        RMS errors (keys rms_force_error_<variant>_N, rms_wheel_dz_error_<variant>_m)
        shown in the legend.
    """
    from matplotlib.figure import Figure  # `snc modes` imports pipeline.fe, draws nothing
    fig = Figure(figsize=(10, 6.5))
    a1, a2 = fig.subplots(2, 1, sharex=True)
    first = table[table.variant == table.variant.iloc[0]]
    a1.plot(first.s_m, first.Q_mbs_N / 1e3, "k-", lw=2.0, label="MBS (exudyn)")
    a2.plot(first.s_m, first.wheel_dz_mbs_m * 1e3, "k-", lw=2.0, label="MBS (exudyn)")
    key = {"calibrated/mbs": "calibrated", "rigid/static": "rigid_static"}
    has = lambda k: summary is not None and f"rms_force_error_{k}_N" in summary and f"rms_wheel_dz_error_{k}_m" in summary
    for variant, rows in table.groupby("variant", sort=False):
        st = dict(_STYLE.get(variant, dict(lw=1.0, label=variant)))
        lab = st.pop("label")
        k = key.get(variant)
        f_lab = lab + (f", RMS error {summary[f'rms_force_error_{k}_N'] / 1e3:.2f} kN"
                       if has(k) else "")
        z_lab = lab + (f", RMS error {summary[f'rms_wheel_dz_error_{k}_m'] * 1e6:.1f} µm"
                       if has(k) else "")
        a1.plot(rows.s_m, rows.Q_N / 1e3, label=f_lab, **st)
        a2.plot(rows.s_m, rows.wheel_dz_m * 1e3, label=z_lab, **st)
    a1.set_ylabel("vertical contact force Q (kN)")
    a2.set_ylabel("wheel vertical displacement (mm)")
    a2.set_xlabel("position along the route s (m)")
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    title = "Wheel passage over the FE region"
    if summary and "headline_rms_ratio" in summary:
        title += f" (calibrated / rigid-static force RMS error = {summary['headline_rms_ratio']:.2f}"
        if summary.get("run_in_m"):
            title += f" after a {summary['run_in_m']:.2f} m run-in"
        title += ")"
    a1.set_title(title)
    fig.tight_layout()
    return fig


def plot_eta_study(study: pd.DataFrame, chosen_eta: float):
    """Receptance misfit (dB) against the pad loss factor η; the chosen η marked."""
    from matplotlib.figure import Figure  # `snc modes` imports pipeline.fe, draws nothing
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    ax.plot(study.eta, study.misfit_db, "o-", label="both points")
    for col, lab in (("misfit_sleeper_db", "over a sleeper"), ("misfit_midspan_db", "mid-span")):
        if col in study:
            ax.plot(study.eta, study[col], ".--", lw=0.9, label=lab)
    ax.axvline(chosen_eta, color="tab:red", lw=1.0, label=f"chosen η = {chosen_eta:g}")
    ax.set_xlabel("pad loss factor η")
    ax.set_ylabel("vertical receptance misfit (dB RMS)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_subsurface(table: pd.DataFrame, info: dict | None = None):
    """Principal shear stress against depth under the wheel: FE + Hertz and Hertz alone."""
    from matplotlib.figure import Figure  # `snc modes` imports pipeline.fe, draws nothing
    fig = Figure(figsize=(5.5, 5))
    ax = fig.subplots()
    d = table.depth_m.to_numpy() * 1e3
    ax.plot(table.tau_max_Pa / 1e6, d, "-", color="tab:blue", label="FE global + Hertz local")
    ax.plot(table.tau_max_hertz_Pa / 1e6, d, "--", color="tab:orange", label="Hertz half-space only")
    ax.invert_yaxis()
    ax.set_xlabel("max principal shear stress (MPa)")
    ax.set_ylabel("depth below the running surface (mm)")
    if info:
        ax.set_title(f"under the wheel at x = {info['subsurface_x_m']:.2f} m, "
                     f"Q = {info['subsurface_Q_N'] / 1e3:.1f} kN", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
