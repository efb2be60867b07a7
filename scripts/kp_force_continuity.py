"""Continuity of the Kik-Piotrowski law's wheelset force in the wheelset's position.

Runs the default vehicle with ``mbs.contact_law = kik_piotrowski`` (diverging facing move,
leading axle from ``--lead-start`` m past the toe) for ``--t-end`` s, takes the leading
wheelset's last recorded state and sweeps its lateral (y), vertical (z) and longitudinal
(x) coordinate in small steps, evaluating the compiled law at fixed rail displacements.
It prints, per coordinate, the median force increment per step and the largest
departure from it: a law that is continuous at the Newton tolerance (10 N absolute,
`pipeline.mbs.passage.simulate_passage`) has departures of the order of the median
increment; a jump shows as a departure many times larger.

    OMP_NUM_THREADS=1 python scripts/kp_force_continuity.py [--lead-start -0.5] [--t-end 0.42]

Measured 2026-12-21 (commit of this script; loaded machine): exudyn's Newton fails at
t = 0.4299-0.4306 s (leading axle 4.28 m past the toe) with the law's linearised
Jacobian AND with a full central-difference Jacobian of the law (same place), so the
failure is in the law, not in its Jacobian. At the last converged state the leading outer
wheel is in two-point flange contact on the switch rail (patches at 67 deg, N 19 kN, and
34 deg, N 51 kN). Sweeps from that state:
* lateral, 10 nm steps over 2 um: median dFy -8.2 N per step, a jump of 98 N (Fz 66 N)
  where the flange patch's area grows by a strip (a 3.549 -> 3.598 mm, N -109 N);
* longitudinal, 1 um steps over 0.2 mm: median dFy -25 N, a jump of 690 N (Fz 1208 N)
  where the flange patch takes strips from the saddle side (centroid -34.77 -> -34.53 mm,
  b 1.79 -> 2.09 mm, N +2.2 kN, angle 67.15 -> 66.06 deg);
* vertical: continuous (departures below 1.2 N per 10 nm step);
* coarser, the split/merged blend of the two flange patches (saddle prominence between
  SADDLE_LO and SADDLE_HI) flattens Fy over ~15 um of lateral travel (lateral stiffness
  from 1.2e9 N/m to ~0 and back), continuous but with a kink at each end.
Jumps of 0.1-1.2 kN are 10-100 times the Newton tolerance: where the step's solution falls
on one, Newton has no root to converge to at any step size. The candidates in
`pipeline.contact.kik_piotrowski.kp_normal`: a saddle assigns its strips wholly to one
patch (membership jumps when the local maximum of the gap moves to the next strip); the
calibration reads the deepest strip's radius (A = cos(gamma)/(2 r[jp])) and delta0 from
the parabola through the deepest strip and its neighbours, both of which switch with jp;
b_eq = (s_max - s_min)/2 takes a strip's full width the moment it enters.
"""
from __future__ import annotations

import argparse

import numpy as np

from pipeline.config import load_config
from pipeline.contact.profiles import s1002
from pipeline.mbs.passage import _extended_layout, _vehicle_half_length, simulate_passage
from pipeline.mbs.vehicle_model import build_vehicle_model
from pipeline.mbs.track_coupling import NoWheelRailForces
from pipeline.mbs.wheel_rail import KPContactLaw, RouteFrame, build_kp_track
from pipeline.mbs.wheel_rail_compiled import CompiledKPWheelRail
from pipeline.track.turnout import build_turnout
from pipeline.vehicle import manchester_passenger


def sweep(law, model, t, q, v, rz, ry, coord: int, step_m: float, n: int) -> np.ndarray:
    """Leading wheelset's force (n, 3) with coordinate ``coord`` of q[0] moved by 0 ... n-1
    steps of ``step_m`` (rail displacements fixed)."""
    out = np.empty((n, 3))
    for i in range(n):
        qq = q.copy()
        qq[0, coord] += i * step_m
        st = model.coupling.wheelset_state(t, qq, v)
        out[i] = law.evaluate(st, rz, ry)[0][0]
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lead-start", type=float, default=-0.5, help="leading axle start, m past the toe")
    p.add_argument("--t-end", type=float, default=0.42, help="simulated time, s")
    a = p.parse_args()
    cfg = load_config(overrides={"mbs.contact_law": "kik_piotrowski"})
    veh = manchester_passenger()
    half = _vehicle_half_length(veh)
    cfg, layout, _ = _extended_layout(cfg, build_turnout(cfg), 2 * half + 3.0)
    track = build_kp_track(s1002(), layout, cfg.scenario.route)
    s0 = a.lead_start - half
    res = simulate_passage(cfg, layout, veh, track, t_end_s=a.t_end, s_start_m=s0, record_every=1,
                           contact_law="kik_piotrowski")
    st = res.wheelset_states
    t, q, v = st["time_s"][-1], st["q"][-1], st["v"][-1]
    rz, ry = st["rail_z_m"][-1], st["rail_y_m"][-1]
    r = layout.routes[layout.routes.route == cfg.scenario.route]
    frame = RouteFrame.from_plan(r.s_m.to_numpy(), r.x_m.to_numpy(), r.y_m.to_numpy(),
                                 r.heading_rad.to_numpy(), 1, s0)
    law = CompiledKPWheelRail(KPContactLaw(track, frame, friction=cfg.scenario.friction,
                                           shear_modulus_Pa=cfg.track.rail_material.shear_modulus_Pa,
                                           poisson=cfg.track.rail_material.poisson))
    model = build_vehicle_model(veh, NoWheelRailForces(), speed_mps=cfg.scenario.speed_mps)
    print(f"state at t = {t:.4f} s (leading axle {res.wheelsets.x_m.iloc[-4]:.3f} m); newton "
          f"iterations per step {res.info['newton_iterations'] / max(res.info['steps_taken'], 1):.2f}")
    for coord, name, step, n in ((1, "lateral", 1e-8, 201), (2, "vertical", 1e-8, 201),
                                 (0, "longitudinal", 1e-6, 201)):
        f = sweep(law, model, t, q, v, rz, ry, coord, step, n)
        d = np.diff(f, axis=0)
        for k, comp in ((1, "Fy"), (2, "Fz")):
            med = np.median(d[:, k])
            dev = np.abs(d[:, k] - med)
            print(f"{name:>12s} {step:.0e} m steps: {comp} median {med:9.2f} N/step, largest departure "
                  f"{dev.max():9.2f} N at step {dev.argmax()}")


if __name__ == "__main__":
    main()
