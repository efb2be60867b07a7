"""Cost of the crossing in the MBS contact tables: build time with and without the
crossing stations, and the compiled law's evaluation time for a wheelset in the closure
(plain stations) against one at the crossing (wing, nose, check rail stations).

    PYTHONPATH=. python scripts/bench_crossing_tables.py [--route diverging] [--repeat 2000]

Prints the figures; times are wall clock on this machine (shared cores: repeat and
compare on an idle machine before quoting).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

from pipeline.config import load_config
from pipeline.contact.profiles import s1002
from pipeline.mbs.vehicle_model import WheelsetState
from pipeline.mbs.wheel_rail import RouteFrame, WheelRailContact, build_contact_tables
from pipeline.mbs.wheel_rail_compiled import CompiledWheelRail
from pipeline.track.turnout import build_turnout


def _state(tables, s_local_m: float) -> WheelsetState:
    z = float(tables.switch.lookup(np.zeros(1), np.full(1, s_local_m))["axle_z_m"][0]) - tables.z_datum_m - 1e-4
    return WheelsetState(time_s=0.0, position_m=np.array([[0.0, 0.0, z]]), rotation=np.eye(3)[None],
                         velocity_mps=np.array([[11.0, 0.0, 0.0]]),
                         angular_velocity_rad_per_s=np.array([[0.0, -11.0 / 0.46, 0.0]]))


def _time_law(tables, layout, route, s_m, repeat) -> float:
    """Mean wall time (s) of one compiled law evaluation of a wheelset at route s."""
    r = layout.routes[layout.routes.route == route]
    frame = RouteFrame.from_plan(r.s_m.to_numpy(), r.x_m.to_numpy(), r.y_m.to_numpy(),
                                 r.heading_rad.to_numpy(), 1, s_m)
    law = CompiledWheelRail(WheelRailContact(tables, frame))
    st = _state(tables, s_m)
    law.evaluate(st)                          # compile / warm up
    t0 = time.perf_counter()
    for _ in range(repeat):
        law.evaluate(st)
    return (time.perf_counter() - t0) / repeat


def main(argv=None) -> int:
    """Print build times and law evaluation times."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--route", default="diverging", choices=("through", "diverging"))
    ap.add_argument("--repeat", type=int, default=2000)
    a = ap.parse_args(argv)
    cfg = load_config()
    layout = build_turnout(cfg)
    plain_layout = dataclasses.replace(layout, crossing=None)
    t0 = time.perf_counter()
    tb0 = build_contact_tables(s1002(), plain_layout, a.route)
    t_plain = time.perf_counter() - t0
    t0 = time.perf_counter()
    with np.errstate(invalid="ignore"):
        tb1 = build_contact_tables(s1002(), layout, a.route)
    t_cross = time.perf_counter() - t0
    n0, n1 = tb0.switch.s_m.size, tb1.switch.s_m.size
    print(f"route {a.route}: variable-table stations {n0} without the crossing, {n1} with it")
    print(f"tables build: {t_plain:.1f} s without, {t_cross:.1f} s with the crossing "
          f"(+{t_cross - t_plain:.1f} s, {(t_cross - t_plain) / max(n1 - n0, 1):.2f} s per added station)")
    mb = sum(a_.nbytes for a_ in tb1.switch.values.values()) / 1e6
    print(f"variable table geometry fields: {mb:.0f} MB")
    s_closure = 0.5 * (14.0 + tb1.crossing_s_range_m[0])
    s_nose = tb1.crossing_tnp_s_m + 0.3
    for name, tb, s in (("closure, tables without crossing", tb0, s_closure),
                        ("closure, tables with crossing", tb1, s_closure),
                        ("crossing (TNP + 0.3 m), with crossing", tb1, s_nose)):
        dt = _time_law(tb, layout if tb is tb1 else plain_layout, a.route, s, a.repeat)
        print(f"law evaluation, 1 wheelset, {name}: {dt * 1e6:.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
