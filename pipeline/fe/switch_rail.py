"""Quad mesh of the planed switch-rail cross-section for the FE track model; the section's
geometry (frame, head, body, smallest head width) is :mod:`pipeline.track.switch_rail_section`.

Mesh: seven mapped blocks (foot gauge / centre / field, web, head gauge flange / column /
field flange, as :mod:`pipeline.fe.section_mesh`) with node counts fixed once per model
(:func:`switch_section_counts`), so that every station has the same topology and only
the node positions follow head width and height (:func:`switch_rail_section_quads`).
"""

from __future__ import annotations

import numpy as np

from pipeline.fe.mesh import QuadMesh, mapped_block
from pipeline.fe.mesh import _coincident  # same merge rule as merge_quad_meshes
from pipeline.track.switch_rail_section import (FOOT_FIELD_M, FOOT_GAUGE_M, FOOT_THICKNESS_M, HEAD_DEPTH_M,
                                                SwitchGeometry, check_station, station_points, switch_geometry)

__all__ = ["switch_section_counts", "switch_rail_section_quads", "switch_merge_map"]


def switch_section_counts(h_m: float, head_width_m: float, height_below_stock_m: float = 0.0,
                          geo: SwitchGeometry | None = None) -> dict:
    """Cells per block side for element size h_m at the reference station (m).

    Use the widest station of a model as reference: every station is then meshed with
    these counts (fixed topology) and the narrower ones have narrower head-flange cells.
    """
    geo = geo or switch_geometry()
    if not h_m > 0:
        raise ValueError(f"h_m must be > 0, got {h_m}")
    p = station_points(geo, float(head_width_m), float(height_below_stock_m))
    n = lambda length: max(1, int(round(length / h_m)))
    L = lambda pl: float(np.sum(np.linalg.norm(np.diff(pl, axis=0), axis=1)))
    tw = p["tw"]
    return {"col": max(2, n(2 * tw)), "foot_z": n(FOOT_THICKNESS_M), "web_z": n(p["zh"] - p["zf1"]),
            "head_z": n(HEAD_DEPTH_M),
            # the gauge flange at <= 10 mm node spacing: a slide chair can end close to
            # the stock rail's foot edge (track_model), whatever h_m
            "foot_g": max(n(FOOT_GAUGE_M - tw), int(np.ceil((FOOT_GAUGE_M - tw) / 0.010))), "foot_f": n(FOOT_FIELD_M - tw),
            "head_g": n(max(L(p["gauge"]), -tw - p["BL"][0])), "head_f": n(p["fp"] - tw)}


def switch_rail_section_quads(head_width_m: float, height_below_stock_m: float, counts: dict,
                              geo: SwitchGeometry | None = None, material_id: int = 0,
                              merge_map=None) -> QuadMesh:
    """Quad mesh of the switch-rail section at one station (local frame, m).

    Parameters
    ----------
    head_width_m, height_below_stock_m : float
        The station's planing (``layout.switch_slices``), m; head width >= :func:`min_head_width_m`.
    counts : dict
        From :func:`switch_section_counts` (the same for every station of a model).
    geo : SwitchGeometry, optional
    material_id : int
    merge_map : (keep, inv), optional
        Node merge of the seven blocks from a reference station; with it the node
        numbering is identical at every station (fixed topology). Default: computed here.

    Returns
    -------
    QuadMesh
        Quads counter-clockwise in (f, z); boundary nodes on :func:`switch_rail_outline`.
        The merge map used is in the attribute-free tuple returned by
        :func:`switch_merge_map`.
    """
    blocks = _blocks(head_width_m, height_below_stock_m, counts, geo or switch_geometry(), material_id)
    nodes = np.concatenate([b.nodes_m for b in blocks])
    offs = np.cumsum([0] + [len(b.nodes_m) for b in blocks])
    quads = np.concatenate([b.quads + o for b, o in zip(blocks, offs[:-1])])
    mats = np.concatenate([b.material_ids for b in blocks])
    keep, inv = merge_map if merge_map is not None else _coincident(nodes, 1e-7)
    gap = np.max(np.linalg.norm(nodes - nodes[keep][inv], axis=1))
    if gap > 1e-7:
        raise ValueError(f"switch-rail blocks do not conform at this station (gap {gap:.3g} m)")
    return QuadMesh(nodes[keep], inv[quads], mats)


def switch_merge_map(head_width_m: float, height_below_stock_m: float, counts: dict,
                     geo: SwitchGeometry | None = None) -> tuple:
    """(keep, inv) node merge of the seven blocks at a reference station (see
    :func:`switch_rail_section_quads`)."""
    blocks = _blocks(head_width_m, height_below_stock_m, counts, geo or switch_geometry(), 0)
    return _coincident(np.concatenate([b.nodes_m for b in blocks]), 1e-7)


def _blocks(w, dz, n, geo, m):
    w, dz = float(w), float(dz)
    check_station(geo, w, dz)
    p = station_points(geo, w, dz)
    tw, zh, zf0, zf1, fp = p["tw"], p["zh"], p["zf0"], p["zf1"], p["fp"]
    fg, ff = -FOOT_GAUGE_M, FOOT_FIELD_M
    a = lambda y, z: np.array([y, z])
    return [
        # foot: gauge flange, centre, field flange
        mapped_block([a(fg, zf0), a(-tw, zf0), a(-tw, zf1), a(fg, zf1)], n["foot_g"], n["foot_z"], m),
        mapped_block([a(-tw, zf0), a(tw, zf0), a(tw, zf1), a(-tw, zf1)], n["col"], n["foot_z"], m),
        mapped_block([a(tw, zf0), a(ff, zf0), a(ff, zf1), a(tw, zf1)], n["foot_f"], n["foot_z"], m),
        # web
        mapped_block([a(-tw, zf1), a(tw, zf1), a(tw, zh), a(-tw, zh)], n["col"], n["web_z"], m),
        # head: column, gauge flange (outline on two sides), planed field flange
        mapped_block([a(-tw, zh), a(tw, zh), p["tr"], p["tl"]], n["col"], n["head_z"], m,
                     [None, None, p["top_c"], None]),
        mapped_block([p["BL"], a(-tw, zh), p["tl"], p["TL"]], n["head_g"], n["head_z"], m,
                     [None, None, p["top_l"], p["gauge"]]),
        mapped_block([a(tw, zh), a(fp, zh), p["TR"], p["tr"]], n["head_f"], n["head_z"], m,
                     [None, None, p["top_r"], None]),
    ]
