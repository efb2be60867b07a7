"""Leading wheel across the crossing nose: contact transfer from wing rail to nose.

A short passage of the default configuration (its route, move and speed unless given)
with the crossing's contact stations (pipeline.contact.crossing): the vehicle starts with
its leading axle ``--before`` m ahead of the theoretical nose point (TNP) and runs
``--duration`` s. Prints the transfer position (where the part carrying the larger
vertical load on the crossing-side wheel of the leading axle changes: wing rail, part 0,
to nose, part 1, facing; the reverse trailing), the peak Q and the dip of the wheelset
(its lowest point against its height away from the crossing), writes a
figure (Q per rail part, contact position on the rail, wheelset height against route
position) and a JSON of the numbers.

    PYTHONPATH=. python scripts/figure_crossing_transfer.py --out /tmp/crossing
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.config import load_config  # noqa: E402
from pipeline.contact.profiles import s1002  # noqa: E402
from pipeline.mbs.passage import simulate_passage  # noqa: E402
from pipeline.mbs.wheel_rail import build_contact_tables  # noqa: E402
from pipeline.track.crossing import NOSE, WING  # noqa: E402
from pipeline.track.turnout import build_turnout  # noqa: E402
from pipeline.vehicle import manchester_passenger  # noqa: E402


def transfer_numbers(wr, ws, s_tnp: float, turnout_wheel_side: str, lead: int,
                     x_range_m=(-1.0, 2.0), x_last_station_m: float = np.inf) -> dict:
    """Transfer position and loads of wheelset ``lead``'s crossing-side wheel from the
    passage tables (wheel_rail, wheelsets), with the axle within ``x_range_m`` of the TNP;
    positions relative to the TNP (m). The transfer is the first recorded position, in
    the order of travel and before ``x_last_station_m`` (past it part 0 is the plain
    rail), where the part carrying the larger load changes (wing to nose facing, nose to
    wing trailing)."""
    w = wr[(wr.wheelset == lead) & (wr.side == turnout_wheel_side)]
    w = w[(w.x_m - s_tnp >= x_range_m[0]) & (w.x_m - s_tnp <= x_range_m[1])]
    by = w.groupby("time_s")
    x = by.x_m.first().to_numpy() - s_tnp
    q_part = {p: w[w.rail_part == p].groupby("time_s").Q_N.sum().reindex(by.x_m.first().index,
                                                                          fill_value=0.0).to_numpy()
              for p in (WING, NOSE)}
    on_nose = q_part[NOSE] > q_part[WING]
    inside = np.flatnonzero(x < x_last_station_m)
    loaded = inside[(q_part[NOSE] + q_part[WING])[inside] > 0]
    k = None
    if loaded.size:
        change = loaded[on_nose[loaded] != on_nose[loaded[0]]]
        k = int(change[0]) if change.size else None
    z = ws[ws.wheelset == lead].set_index("time_s").z_m.reindex(by.x_m.first().index).to_numpy()
    before = z[(x < -0.5) | (x > 1.5)].mean()
    q_tot = q_part[WING] + q_part[NOSE]
    return {"transfer_s_from_tnp_m": None if k is None else float(x[k]),
            "peak_Q_N": float(q_tot.max()), "peak_Q_s_from_tnp_m": float(x[int(np.argmax(q_tot))]),
            "dip_m": float(before - z.min()), "dip_s_from_tnp_m": float(x[int(np.argmin(z))]),
            "x": x, "q_wing": q_part[WING], "q_nose": q_part[NOSE], "z": z - before}


def main(argv=None) -> int:
    """Run the short passage, print the numbers, write figure and JSON to --out."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--route", default=None)
    ap.add_argument("--move", default=None, choices=("facing", "trailing"))
    ap.add_argument("--speed", type=float, default=None, help="m/s")
    ap.add_argument("--before", type=float, default=1.0,
                    help="leading axle this far ahead of the TNP at the start (m, in the direction of travel)")
    ap.add_argument("--duration", type=float, default=0.25, help="s")
    ap.add_argument("--step", type=float, default=1e-3, help="s")
    a = ap.parse_args(argv)
    cfg = load_config()
    sc = cfg.scenario
    over = {}
    if a.route:
        over["scenario.route"] = a.route
    if a.speed:
        over["scenario.speed_mps"] = a.speed
    if a.move:
        over["scenario.move"] = a.move
    if over:
        cfg = load_config(overrides=over)
        sc = cfg.scenario
    layout = build_turnout(cfg)
    veh = manchester_passenger()
    t0 = time.perf_counter()
    tables = build_contact_tables(s1002(), layout, sc.route, young_Pa=cfg.track.rail_material.young_Pa,
                                  poisson=cfg.track.rail_material.poisson)
    t_tab = time.perf_counter() - t0
    half = veh.geometry.bogie_semi_spacing_m + veh.geometry.semi_wheelbase_m
    s_tnp = tables.crossing_tnp_s_m
    t0 = time.perf_counter()
    d = 1 if sc.move == "facing" else -1
    # the crossing zone at the stage's crossing step (mbs.crossing_time_step_s), scaled with --step
    dtc = a.step * cfg.mbs.crossing_step_s() / cfg.mbs.time_step_s
    res = simulate_passage(cfg, layout, veh, tables, t_step_s=a.step, crossing_time_step_s=dtc, t_end_s=a.duration,
                           s_start_m=s_tnp - d * (a.before + half), record_every=1)
    t_sim = time.perf_counter() - t0
    wr, ws = res.wheel_rail, res.wheelsets
    x_ws = ws.groupby("wheelset").x_m.max()
    lead = int(x_ws.idxmax() if d == 1 else x_ws.idxmin())
    # the crossing is on the closed switch rail's side: the vehicle's left if m = +1
    m = tables.switch_side * d
    turnout_side = "left" if m == 1 else "right"
    x_end = tables.crossing_s_range_m[1] - s_tnp      # past it: the plain table (part 0)
    n = transfer_numbers(wr, ws, s_tnp, turnout_side, lead, x_last_station_m=x_end)
    geo = layout.crossing
    out = {"route": sc.route, "move": sc.move, "speed_mps": sc.speed_mps, "time_step_s": a.step,
           "crossing_source": geo.source, "crossing_ratio": float(1 / np.tan(geo.angle_rad)),
           "real_point_s_from_tnp_m": geo.real_point_s_m, "lead_wheelset": lead,
           "last_crossing_station_s_from_tnp_m": x_end,
           "turnout_wheel_side": str(turnout_side),
           **{k: v for k, v in n.items() if not isinstance(v, np.ndarray)},
           "rail_parts_seen": sorted(int(p) for p in wr[(wr.wheelset == lead)].rail_part.unique()),
           "check_rail_contacts": int(((wr.rail_part == 2) & (wr.Q_N.abs() + wr.Y_N.abs() > 0)).sum()),
           "tables_s": t_tab, "simulate_s": t_sim}
    os.makedirs(a.out, exist_ok=True)
    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(n["x"], n["q_wing"] / 1e3, label="wing rail (part 0; plain rail past the last station)")
    ax[0].plot(n["x"], n["q_nose"] / 1e3, label="nose (part 1)")
    ax[0].set_ylabel("Q (kN)")
    ax[0].legend()
    w = wr[(wr.wheelset == lead) & (wr.side == turnout_side) & (wr.Q_N > 0)
           & (wr.x_m - s_tnp >= -1.0) & (wr.x_m - s_tnp <= 2.0)]
    past = w.x_m - s_tnp > x_end
    for p, lab, sel in ((WING, "wing rail", ~past), (NOSE, "nose", ~past), (WING, "plain (run-off)", past)):
        q = w[(w.rail_part == p) & sel]
        ax[1].plot(q.x_m - s_tnp, q.y_contact_m * 1e3, ".", ms=2, label=lab)
    ax[1].set_ylabel("contact on the rail, y (mm, to field)")
    ax[1].legend()
    ax[2].plot(n["x"], n["z"] * 1e3)
    ax[2].set_ylabel("wheelset height change (mm)")
    ax[2].set_xlabel("leading axle position from the theoretical nose point (m)")
    if n["transfer_s_from_tnp_m"] is not None:
        for x_ in ax:
            x_.axvline(n["transfer_s_from_tnp_m"], color="k", lw=0.6, ls="--")
            x_.axvline(geo.real_point_s_m, color="r", lw=0.6, ls=":")
            x_.axvline(x_end, color="0.5", lw=0.6, ls="-.")
    tr = out["transfer_s_from_tnp_m"]
    fig.suptitle(f"{sc.route} {sc.move} {sc.speed_mps:g} m/s: transfer at "
                 f"{'none' if tr is None else f'{tr:.3f}'} m from the TNP (dashed); real point dotted,\n"
                 "last crossing station dash-dot", fontsize=10)
    fig.tight_layout()
    tmp = os.path.join(a.out, ".crossing_transfer.png.tmp")
    fig.savefig(tmp, format="png", dpi=100)
    os.replace(tmp, os.path.join(a.out, "crossing_transfer.png"))
    tmp = os.path.join(a.out, ".crossing_transfer.json.tmp")
    with open(tmp, "w") as f:
        json.dump(out, f, indent=1)
    os.replace(tmp, os.path.join(a.out, "crossing_transfer.json"))
    for k, v in out.items():
        print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
