"""Why E = kL/A misses the rail-seat stiffness: the FE seat's compliance taken apart.

Usage: PYTHONPATH=. python scripts/pad_calibration_study.py [--centre-x X]

The calibration's seat sub-model (pipeline.fe.track_model.seat_stiffness_N_per_m: the
rail over the railpad's length, railpad, steel baseplate, baseplate pad, its bottom
held, a section-weighted load on the rail) is evaluated with the pad moduli at E = kL/A
(scale 1) and with one part at a time made rigid (Young's modulus x 1000), so that the
compliance 1/k splits into the pads' own (uniaxial compression: the declared 1/k_seat),
the rail foot's bending and local deformation over the railpad, and the baseplate's
bending over the baseplate pad; then with the railpad modulus from its nominal area
(the pad's footprint against the rail foot's), and on a finer seat mesh (the mesh's
share). Finally the seat's static test of the calibrated model
(pipeline.fe.calibration.seat_static_test) for the whole seat and for the railpad alone.

Measured (default config, fe.centre 4.824 m = the default hotspot, 2026-12-20):
printed by this script; the figures are quoted in pipeline/fe/calibration.py's docstring.
"""

import argparse
import dataclasses

import numpy as np

from pipeline.config import load_config
from pipeline.fe.calibration import seat_static_test
from pipeline.fe.track_model import build_track_fe, mesh_track_fe, pad_modulus_Pa, seat_stiffness_N_per_m
from pipeline.fe.assembly import Material
from pipeline.track import build_turnout


def seat_args(config, layout, centre_x):
    tm = mesh_track_fe(config, layout, centre_x, hotspot_rail=0)
    j = int(np.argmin(np.abs(tm.sleeper_x_m - centre_x)))
    xp, xb, yb = tm.seat_grids[j]
    r = tm.hotspot_rail
    c = tm.rail_centre_y_m
    return tm, (tm.section_quads[r], xp, tm.seat_y_m[r] - c[r], yb[r] - c[r], xb, tm.z_railpad_m,
                tm.z_baseplate_m, tm.z_baseplate_pad_m)


def materials(config, tm, rp_scale=1.0, bpp_scale=1.0, rigid=(), nominal_area=False):
    t, fe = config.track, config.fe
    rp, bpp = t.railpad, t.baseplate_pad
    w = tm.railpad_width_m[tm.hotspot_rail]
    area = (rp.width_m if nominal_area else w) * rp.length_m
    E_rp = pad_modulus_Pa(rp.stiffness_N_per_m, rp.thickness_m, area) * rp_scale
    E_bpp = pad_modulus_Pa(bpp.stiffness_N_per_m, bpp.thickness_m, bpp.length_m * bpp.width_m) * bpp_scale
    m = [Material(t.rail_material.young_Pa, t.rail_material.poisson, t.rail_material.density_kg_per_m3),
         Material(E_rp, fe.pad_poisson, fe.pad_density_kg_per_m3),
         Material(t.baseplate.young_Pa, t.baseplate.poisson, t.baseplate.density_kg_per_m3),
         Material(E_bpp, fe.pad_poisson, fe.pad_density_kg_per_m3)]
    for i in rigid:
        m[i] = dataclasses.replace(m[i], E_Pa=m[i].E_Pa * 1e3)
    return m


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--centre-x", type=float, default=4.824268547276321)
    args = ap.parse_args()
    cfg = load_config(overrides={"fe.centre": args.centre_x})
    layout = build_turnout(cfg)
    k_rp, k_bpp = cfg.track.railpad.stiffness_N_per_m, cfg.track.baseplate_pad.stiffness_N_per_m
    k_seat = cfg.track.rail_seat_stiffness_N_per_m()
    tm, sa = seat_args(cfg, layout, args.centre_x)
    k = {}
    k["as meshed, E = kL/A"] = seat_stiffness_N_per_m(*sa, materials(cfg, tm))
    k["rigid rail"] = seat_stiffness_N_per_m(*sa, materials(cfg, tm, rigid=(0,)))
    k["rigid baseplate"] = seat_stiffness_N_per_m(*sa, materials(cfg, tm, rigid=(2,)))
    k["rigid rail and baseplate"] = seat_stiffness_N_per_m(*sa, materials(cfg, tm, rigid=(0, 2)))
    k["railpad E from its nominal area"] = seat_stiffness_N_per_m(*sa, materials(cfg, tm, nominal_area=True))
    fine = load_config(overrides={"fe.centre": args.centre_x,
                                  "fe.section_element_size_m": cfg.fe.section_element_size_m / 2,
                                  "fe.substructure_element_size_m": cfg.fe.substructure_element_size_m / 2})
    tm_f, sa_f = seat_args(fine, layout, args.centre_x)
    k["finer seat mesh (section and substructure sizes / 2)"] = seat_stiffness_N_per_m(*sa_f, materials(fine, tm_f))
    print(f"declared: railpad {k_rp / 1e6:.0f} MN/m, baseplate pad {k_bpp / 1e6:.0f} MN/m, "
          f"in series {k_seat / 1e6:.1f} MN/m ({1e9 / k_seat:.3f} um/kN)")
    print(f"railpad footprint as meshed {tm.railpad_width_m[0] * 1e3:.1f} mm wide (nominal "
          f"{cfg.track.railpad.width_m * 1e3:.0f} mm), baseplate pad "
          f"{cfg.track.baseplate_pad.length_m * 1e3:.0f} x {cfg.track.baseplate_pad.width_m * 1e3:.0f} mm")
    for name, v in k.items():
        print(f"  {name:55s} k = {v / 1e6:7.1f} MN/m  1/k = {1e9 / v:6.3f} um/kN")
    c = {n: 1 / v for n, v in k.items()}
    base = c["rigid rail and baseplate"]
    total = c["as meshed, E = kL/A"]
    rail_part = c["as meshed, E = kL/A"] - c["rigid rail"]
    bp_part = c["as meshed, E = kL/A"] - c["rigid baseplate"]
    print("compliance of the seat at E = kL/A, um/kN:")
    print(f"  pads in uniaxial compression (both steel parts rigid)   {base * 1e9:6.3f}  "
          f"({base / total:5.1%}; declared {1e9 / k_seat:.3f})")
    print(f"  rail-foot bending and local deformation                 {rail_part * 1e9:6.3f}  ({rail_part / total:5.1%})")
    print(f"  baseplate bending over the baseplate pad                {bp_part * 1e9:6.3f}  ({bp_part / total:5.1%})")
    rest = total - base - rail_part - bp_part
    print(f"  interaction (remainder)                                 {rest * 1e9:6.3f}  ({rest / total:5.1%})")
    mesh_share = c["as meshed, E = kL/A"] / c["finer seat mesh (section and substructure sizes / 2)"] - 1
    print(f"  mesh: the default seat mesh's compliance is {mesh_share:+.1%} of the finer mesh's")
    # the scale the calibration needs if only the baseplate pad takes it
    lo, hi = 1.0, 20.0
    for _ in range(60):
        mid = np.sqrt(lo * hi)
        kk = seat_stiffness_N_per_m(*sa, materials(cfg, tm, bpp_scale=mid))
        lo, hi = (mid, hi) if kk < k_seat else (lo, mid)
    print(f"baseplate pad alone scaled to reach {k_seat / 1e6:.0f} MN/m: x{np.sqrt(lo * hi):.3f} "
          f"(the calibration scales both pads by the same factor)")
    model = build_track_fe(cfg, layout, args.centre_x, hotspot_rail=0)
    print(f"calibrated model: pad modulus scale x{model.calibration.seat_calibration.pad_modulus_scale:.4f}")
    # a plain seat (not a slide-chair seat of the switch panel): rail 1, the seat nearest the centre
    for parts in (("railpad", "baseplate", "baseplate_pad"), ("railpad",)):
        st = seat_static_test(model, rail=1, parts=parts)
        print(f"static test ({'+'.join(parts)}, rail 1, seat {st['seat']}, {st['loads_N'][0] / 1e3:.0f}-"
              f"{st['loads_N'][1] / 1e3:.0f} kN on the head): {st['stiffness_N_per_m'] / 1e6:.1f} MN/m, "
              f"{st['deflection_per_kN_m'] * 1e6:.3f} um/kN; declared {st['declared_N_per_m'] / 1e6:.0f} MN/m, "
              f"ratio {st['ratio']:.3f}")


if __name__ == "__main__":
    main()
