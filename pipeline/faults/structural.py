"""Structural faults: each kind a local change of the FE track's stiffness and damping.

A structural fault kind of :mod:`pipeline.faults.kinds` has its change builder here,
registered with :func:`structural_change_of`; :func:`structural_change` turns a
scenario into the :class:`~pipeline.fe.reanalysis.StiffnessChange` the FE response
provider re-analyses (:meth:`pipeline.fe.provider.FEResponseProvider.modified`). Each
change is stored as dense blocks dK, dC on the few DOFs it touches:

- switch-rail crack: E of the rail elements in a region (position, depth below the
  running surface, length along the rail, optional width) scaled by 1 - severity; on
  rail 0, 1 or, in the switch panel, the planed switch rail itself (:func:`crack_rail`);
- transverse crack (:func:`transverse_crack_fault`): a crack of depth a (m) from the
  running surface through the rail section at x, as the rotational spring of a cracked
  beam section (Dimarogonas 1996; Tada, Paris & Irwin's single-edge-crack stress
  intensity factor in bending), smeared over the one element slab of the rail at x;
- railpad deterioration: E of the railpad elements at a rail seat scaled by 1 - severity
  (on the switch rail: the pad under its slide chair at that sleeper);
- hanging / voided sleeper: the ballast springs and dashpots of a sleeper scaled by
  1 - severity (1 removes them);
- loose fastening (:func:`loose_fastening_fault`): the seat's clamps (two-node springs
  of the healthy model) scaled by 1 - severity, the railpad layer's shear (the foot's
  lateral and longitudinal restraint) likewise, and the pad's outer strips under both
  toes (the linearised lift-off of an unclamped foot) likewise; the middle third of the
  foot keeps its bearing.

Element changes are (f - 1) K_e (K_e is linear in E at fixed nu, also after condensing
the incompatible modes) or K_e(D') - K_e(D); stiffness-proportional damping changes by
beta_material dK. Spring changes are read from the assembled matrices: a grounded
spring is what the diagonal holds beyond the element contributions.

Pad, fastening and sleeper faults snap to the sleeper nearest the scenario's location, so
their DOF sets recur across severities (``recurring_dofs``: the re-analysis caches the
healthy solves on them); a crack's region is continuous and never recurs.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from scipy.integrate import quad

from pipeline.faults.kinds import fault_kind
from pipeline.fe import hex8
from pipeline.fe.assembly import element_dofs, element_stiffness, material_arrays
from pipeline.fe.reanalysis import StiffnessChange
from pipeline.fe.structure import named_nodes, rail_part, rail_seat_nodes

__all__ = ["crack_fault", "transverse_crack_fault", "crack_compliance_integral", "cracked_slab_factor",
           "pad_fault", "loose_fastening_fault", "KERN_HALF_WIDTH_FRACTION", "voided_sleeper_fault", "crack_rail",
           "structural_change", "structural_change_of", "STRUCTURAL_CHANGES", "nearest_sleeper"]

#: kind name -> builder (model, params) -> StiffnessChange
STRUCTURAL_CHANGES: dict[str, Callable] = {}


def structural_change_of(name: str):
    """Decorator: the change builder ``(model, params) -> StiffnessChange`` of structural
    fault kind ``name`` (a registered kind of category "structural")."""
    def register(fn):
        if fault_kind(name).category != "structural":
            raise ValueError(f"{name!r} is not a structural fault kind")
        STRUCTURAL_CHANGES[name] = fn
        return fn
    return register


def structural_change(model, scenario) -> StiffnessChange:
    """The :class:`StiffnessChange` of a structural scenario on the FE model ``model``."""
    try:
        build = STRUCTURAL_CHANGES[scenario.fault_kind]
    except KeyError:
        raise ValueError(f"no structural change registered for fault kind {scenario.fault_kind!r}") from None
    return build(model, scenario.params)


def nearest_sleeper(model, x_m: float) -> int:
    """Index of the model's sleeper (bearer) nearest x (m)."""
    return int(np.argmin(np.abs(np.asarray(model.sleeper_x_m) - x_m)))


def _severity(severity):
    s = float(severity)
    if not 0.0 <= s <= 1.0:
        raise ValueError(f"severity must be in [0, 1], got {severity!r}")
    return s


def _element_change(model, eids, D_new, kind, params, formulation="incompatible", recurring_dofs=True):
    """dK = K_e(D_new) - K_e(D) assembled on the elements' DOFs; dC = beta dK."""
    eids = np.unique(np.asarray(eids, dtype=np.int64))
    if eids.size == 0:
        raise ValueError(f"{kind}: no elements selected by {params}")
    mesh = model.mesh
    E, nu, _, beta = material_arrays(mesh, model.materials)
    X = mesh.nodes_m[mesh.elements[eids]]
    D_old = hex8.isotropic_elasticity(E[eids], nu[eids])
    dKe = element_stiffness(X, D_new(D_old), formulation) - element_stiffness(X, D_old, formulation)
    edofs = element_dofs(mesh.elements[eids])
    dofs = np.unique(edofs)
    loc = np.searchsorted(dofs, edofs)
    m = len(dofs)
    dK = np.zeros((m, m))
    dC = np.zeros((m, m))
    nd = edofs.shape[1]                      # 24 (hex8) or 60 (hex20)
    r = np.repeat(loc, nd, axis=1).reshape(len(eids), nd, nd)
    c = np.tile(loc, (1, nd)).reshape(len(eids), nd, nd)
    np.add.at(dK, (r, c), dKe)
    np.add.at(dC, (r, c), dKe * beta[eids][:, None, None])
    return StiffnessChange(kind, params, dofs, 0.5 * (dK + dK.T), 0.5 * (dC + dC.T), eids,
                           recurring_dofs=recurring_dofs)


def _rail_elements(model, rail):
    """Elements of one rail body: its element set ("rail0", "rail1", "switch_rail") when
    the model names it; else (a model without element sets) the elements of the
    material(s) touching its running-surface nodes.

    The named set matters: both rails and the switch rail share one steel material, so
    the material rule alone would also crack the other rails' heads at the same x."""
    part = rail_part(model, rail)
    named = (getattr(model, "element_sets", None) or {}).get(part.element_set)
    if named is not None:
        return np.asarray(named, dtype=np.int64)
    top = named_nodes(model, part.running_top)
    mesh = model.mesh
    touch = np.isin(mesh.elements, top).any(axis=1)
    mats = np.unique(mesh.material_ids[touch])
    return np.flatnonzero(np.isin(mesh.material_ids, mats))


def _seat_x(model, sleeper):
    sx = np.asarray(model.sleeper_x_m, dtype=float)
    if not 0 <= sleeper < len(sx):
        raise ValueError(f"sleeper must be in 0..{len(sx) - 1}, got {sleeper!r}")
    half = 0.5 * np.min(np.diff(sx)) if len(sx) > 1 else np.inf
    return sx[sleeper], half


def _pad_elements(model, sleeper, rail, top_layer_only=False):
    """Railpad elements under rail ``rail`` at ``sleeper``: the elements touching the
    rail seat from below, and (unless top_layer_only) all elements of their material in
    that seat's footprint."""
    x0, half = _seat_x(model, sleeper)
    named = (getattr(model, "element_sets", None) or {}).get(f"railpad{rail}_s{sleeper}")
    mesh = model.mesh
    seats = rail_seat_nodes(model, rail)
    if named is not None and not top_layer_only:
        return np.asarray(named, dtype=np.int64)
    X = mesh.nodes_m
    seats = seats[np.abs(X[seats, 0] - x0) < half]
    c = X[mesh.elements].mean(axis=1)
    z_foot = X[seats, 2].min()
    touch = np.flatnonzero(np.isin(mesh.elements, seats).any(axis=1) & (c[:, 2] < z_foot))
    if top_layer_only or touch.size == 0:
        return touch
    mats = np.unique(mesh.material_ids[touch])
    y0, y1 = X[seats, 1].min(), X[seats, 1].max()
    foot = (np.abs(c[:, 0] - x0) < half) & (c[:, 1] > y0) & (c[:, 1] < y1)
    return np.flatnonzero(np.isin(mesh.material_ids, mats) & foot & (c[:, 2] < z_foot))


def crack_fault(model, x_m: float, depth_m: float, length_m: float, severity: float,
                rail=0, width_m: float | None = None, y_m: float | None = None) -> StiffnessChange:
    """Switch-rail crack as local stiffness loss: E of rail elements scaled by 1 - severity.

    Elements of rail ``rail`` (0, 1 or "switch": the planed switch rail) whose centroid
    lies within ``length_m / 2`` of ``x_m``, less than ``depth_m`` below the running
    surface and (if given) within ``width_m / 2`` of the lateral position ``y_m`` get
    E (1 - s). A crack that contains no element centroid (smaller than the elements) is
    smeared into the elements it overlaps: E / (1 + f_x (1 / (1 - s f_z) - 1)), f_x and
    f_z the element's length and depth fractions inside the cracked box (the cracked
    layer in parallel with the sound one, the cracked length in series with the rest)
    (default: the rail's running-surface line; on the switch rail both its height and
    lateral position are taken at ``x_m``: the head is lowered and narrower near the toe).
    """
    s = _severity(severity)
    for n, v in (("depth_m", depth_m), ("length_m", length_m)):
        if not v > 0:
            raise ValueError(f"{n} must be > 0, got {v!r}")
    mesh = model.mesh
    X = mesh.nodes_m
    part = rail_part(model, rail)
    top = named_nodes(model, part.running_top)
    if part.is_switch:
        top = top[np.argsort(X[top, 0], kind="stable")]
        if not X[top[0], 0] - 1e-9 <= x_m <= X[top[-1], 0] + 1e-9:
            raise ValueError(f"x_m = {x_m!r} m is outside the switch rail's meshed range "
                             f"[{X[top[0], 0]:.4g}, {X[top[-1], 0]:.4g}] m")
        z_top = float(np.interp(x_m, X[top, 0], X[top, 2]))
        y_c = float(np.interp(x_m, X[top, 0], X[top, 1])) if y_m is None else y_m
    else:
        z_top, y_c = X[top, 2].max(), (np.median(X[top, 1]) if y_m is None else y_m)
    el = np.sort(_rail_elements(model, rail))
    Xe = X[mesh.elements[el]]
    c = Xe.mean(axis=1)
    lateral = np.ones(len(el), bool) if width_m is None else np.abs(c[:, 1] - y_c) < width_m / 2
    sel = (np.abs(c[:, 0] - x_m) < length_m / 2) & (c[:, 2] > z_top - depth_m) & lateral
    factor = np.full(int(sel.sum()), 1.0 - s)
    if not sel.any():
        # a crack smaller than the elements (default: 50 mm x 10 mm against 75 mm x
        # 25 mm at the hotspot) contains no centroid: smear it into the elements it
        # overlaps, the cracked depth fraction f_z in parallel with the sound one and
        # the cracked length fraction f_x in series with the rest of the element
        lo, hi = Xe.min(axis=1), Xe.max(axis=1)
        fx = np.clip((np.minimum(hi[:, 0], x_m + length_m / 2) - np.maximum(lo[:, 0], x_m - length_m / 2))
                     / (hi[:, 0] - lo[:, 0]), 0.0, 1.0)
        fz = np.clip((hi[:, 2] - np.maximum(lo[:, 2], z_top - depth_m)) / (hi[:, 2] - lo[:, 2]), 0.0, 1.0)
        sel = (fx > 0) & (fz > 0) & lateral
        factor = 1.0 / (1.0 + fx[sel] * (1.0 / np.maximum(1.0 - s * fz[sel], 1e-12) - 1.0))
    params = dict(x_m=x_m, depth_m=depth_m, length_m=length_m, severity=s, rail=rail, width_m=width_m)
    return _element_change(model, el[sel], lambda D: factor[:, None, None] * D, "switch_rail_crack", params,
                           recurring_dofs=False)


def _tada_bending_factor(alpha: float) -> float:
    """F(a/h) of the single-edge-cracked strip in pure bending, K = sigma sqrt(pi a) F
    (Tada, Paris & Irwin, The Stress Analysis of Cracks Handbook, 3rd ed. 2000, p. 52;
    better than 0.5 % for any a/h)."""
    t = 0.5 * np.pi * alpha
    return float(np.sqrt(np.tan(t) / t) * (0.923 + 0.199 * (1.0 - np.sin(t)) ** 4) / np.cos(t))


def crack_compliance_integral(alpha: float) -> float:
    """f(alpha) = integral_0^alpha s F(s)^2 ds (-), the dimensionless compliance of a
    single-edge crack of relative depth alpha = a/h in bending, F the Tada factor.

    The crack's rotational compliance (Dimarogonas, A. D., 1996, Vibration of cracked
    structures: a state of the art review, Eng. Fract. Mech. 55(5), 831-857) follows by
    Castigliano from the energy release rate G = K^2 (1 - nu^2) / E:
    c = 72 pi (1 - nu^2) f(alpha) / (E b h^2) = 6 pi (1 - nu^2) h f(alpha) / (E I)
    (rad/(N m)) for a rectangular b x h section. 0 <= alpha < 1.
    """
    a = float(alpha)
    if not 0.0 <= a < 1.0:
        raise ValueError(f"relative crack depth a/h must be in [0, 1), got {alpha!r}")
    if a == 0.0:
        return 0.0
    return float(quad(lambda s: s * _tada_bending_factor(s) ** 2, 0.0, a, limit=200)[0])


def cracked_slab_factor(depth_m: float, height_m: float, slab_length_m: float, poisson: float) -> float:
    """Young's modulus factor phi (-) of a beam slab of length L that carries the crack's
    rotational compliance: L / (phi E I) = L / (E I) + c, c = 6 pi (1 - nu^2) h f(a/h) / (E I)
    (:func:`crack_compliance_integral`), so phi = 1 / (1 + 6 pi (1 - nu^2) (h / L) f(a/h)).
    Independent of E, I and the width: the section enters through its height h only (the
    rectangular section's formula applied to the rail's own I: an equivalent rectangle of
    the same height and second moment)."""
    for n, v in (("depth_m", depth_m), ("height_m", height_m), ("slab_length_m", slab_length_m)):
        if not v > 0:
            raise ValueError(f"{n} must be > 0, got {v!r}")
    f = crack_compliance_integral(depth_m / height_m)
    return 1.0 / (1.0 + 6.0 * np.pi * (1.0 - poisson ** 2) * (height_m / slab_length_m) * f)


#: Largest relative crack depth a/h of :func:`transverse_crack_fault` (the compliance
#: diverges as a/h -> 1: the section is broken).
MAX_CRACK_DEPTH_RATIO = 0.9


def transverse_crack_fault(model, x_m: float, depth_m: float, rail=0) -> StiffnessChange:
    """Transverse crack of depth ``depth_m`` (m) from the running surface through rail
    ``rail`` at ``x_m``, as the rotational spring of a cracked beam section.

    The rail body's elements whose x-extent contains ``x_m`` (one slab of length L, the
    element length there) get E phi, phi from :func:`cracked_slab_factor` with the rail
    body's height h at x (top of its running surface to its foot: on the planed switch
    rail its own, lower section) and its Poisson's ratio: the slab then bends with the
    stiffness of the sound slab in series with the crack's rotational spring (Dimarogonas
    1996). The crack is taken as open under every load (no closure, as the rotational
    spring model assumes); the slab's axial and shear stiffness fall by the same factor.
    ValueError if no slab of the rail contains x or a/h > MAX_CRACK_DEPTH_RATIO.
    """
    if not depth_m > 0:
        raise ValueError(f"depth_m must be > 0, got {depth_m!r}")
    mesh = model.mesh
    el = np.sort(_rail_elements(model, rail))
    Xe = mesh.nodes_m[mesh.elements[el]]
    lo, hi = Xe[:, :, 0].min(axis=1), Xe[:, :, 0].max(axis=1)
    tol = 1e-9
    slab = (lo <= x_m + tol) & (x_m + tol < hi)
    if not slab.any():
        raise ValueError(f"transverse_crack: x_m = {x_m!r} m is outside rail {rail!r}'s meshed range "
                         f"[{lo.min():.4g}, {hi.max():.4g}] m")
    # one slab: where x falls on an element boundary, the elements starting there
    start = lo[slab].max()
    slab &= np.abs(lo - start) < 1e-6
    sel = el[slab]
    h = float(Xe[slab][:, :, 2].max() - Xe[slab][:, :, 2].min())
    L = float(np.median(hi[slab] - lo[slab]))
    if depth_m > MAX_CRACK_DEPTH_RATIO * h:
        raise ValueError(f"transverse_crack: depth_m = {depth_m!r} m exceeds {MAX_CRACK_DEPTH_RATIO:g} of the "
                         f"rail's height {h:.4g} m at x = {x_m:.4g} m (the section is broken)")
    _, nu, _, _ = material_arrays(mesh, model.materials)
    phi = cracked_slab_factor(depth_m, h, L, float(np.median(nu[sel])))
    params = dict(x_m=float(x_m), depth_m=float(depth_m), rail=rail, height_m=h, slab_length_m=L,
                  modulus_factor=float(phi))
    return _element_change(model, sel, lambda D: phi * D, "transverse_crack", params, recurring_dofs=True)


def pad_fault(model, sleeper: int, severity: float, rail=0) -> StiffnessChange:
    """Railpad deterioration: pad E at one rail seat scaled by 1 - severity."""
    s = _severity(severity)
    params = dict(sleeper=sleeper, severity=s, rail=rail)
    if rail_part(model, rail).is_switch:
        # the pad under the slide chair (track_model: "chair_pad_s{j}"); only seats whose
        # pad length lies wholly under the meshed switch rail carry a chair
        _seat_x(model, sleeper)
        el = (getattr(model, "element_sets", None) or {}).get(f"chair_pad_s{sleeper}")
        if el is None:
            chairs = sorted(int(k[len("chair_pad_s"):]) for k in (model.element_sets or {})
                            if k.startswith("chair_pad_s"))
            raise ValueError(f"pad_deterioration: no slide chair under the switch rail at sleeper {sleeper} "
                             f"(chair seats: {chairs})")
        return _element_change(model, el, lambda D: (1 - s) * D, "pad_deterioration", params)
    return _element_change(model, _pad_elements(model, sleeper, rail), lambda D: (1 - s) * D,
                           "pad_deterioration", params)


#: Half-width of the railpad strip that stays in contact under a loose fastening, as a
#: fraction of the seat's width: the middle third (the kern of a tensionless bearing,
#: |e| <= b / 6), see :func:`loose_fastening_fault`.
KERN_HALF_WIDTH_FRACTION = 1.0 / 6.0


def loose_fastening_fault(model, sleeper: int, severity: float, rail=0) -> StiffnessChange:
    """Loose fastening (broken or lost clamp, worn insulator, loose screw) at one rail
    seat of rail 0 or 1, severity s in [0, 1] (1: the clamps have gone).

    The clamps hold the rail foot down on the pad with their toe load (2 x ~10 kN per
    seat) and, with the shoulder or guide plate and the friction the toe load makes,
    restrain it laterally and longitudinally. Their loss, as this linear model carries it:

    1. the clamps' own springs (:func:`pipeline.fe.track_model.fastening_clips`, in the
       healthy K) scaled by 1 - s;
    2. the lateral and longitudinal restraint of the foot on the seat: the shear moduli
       (yz, zx) of the railpad layer under the foot scaled by 1 - s (the foot slides and
       shifts on the pad);
    3. the hold-down: without the toe load the seat carries compression only, and
       under a lateral wheel force (Y, flange contact) with the wheel load Q the foot
       rolls about one edge and the other toe lifts as soon as the eccentricity Y h / Q
       of the seat's load leaves the middle third of the foot (b / 6); ahead of and
       behind the wheel (the uplift wave) the whole foot lifts. A linear model cannot
       open and close a gap: it keeps the railpad in contact only on the middle third of
       the seat's width (:data:`KERN_HALF_WIDTH_FRACTION`, the strip a tensionless
       bearing keeps under any load inside the kern) and scales the whole stiffness of
       the pad layer's outer strips (both toes) by 1 - s (an element straddling the
       kern's edge by 1 - s f, f its width fraction outside the kern). This is the secant stiffness
       of a loaded seat rolled to the edge of its kern: it softens the seat's roll
       (by about (1/3)^3) and its vertical bearing (to about 1/3 of the railpad) for
       every load, where the real seat is softer only while a toe is lifted (stiffer
       when Y is small, softer when the whole foot lifts between the wheels). The
       uplift itself (a gap, its closing impact) is beyond a linear model.

    The pad's bearing under the foot's middle is kept. Not for ``rail="switch"``: a
    switch rail is not fastened to its slide chairs (it slides on them), so there is no
    fastening to loosen (ValueError). A model without clamps (built before them) gets
    2 and 3 only.
    """
    s = _severity(severity)
    if rail_part(model, rail).is_switch:
        raise ValueError("loose_fastening: the switch rail slides on its slide chairs, it has no fastening "
                         "(rail must be 0 or 1)")
    el = _pad_elements(model, sleeper, rail, top_layer_only=True)
    if el.size == 0:
        raise ValueError(f"loose_fastening: no railpad under rail {rail!r} at sleeper {sleeper}")
    mesh = model.mesh
    X = mesh.nodes_m
    Xe = X[mesh.elements[el]]
    x0, half = _seat_x(model, sleeper)
    seats = rail_seat_nodes(model, rail)
    seats = seats[np.abs(X[seats, 0] - x0) < half]
    y0, y1 = X[seats, 1].min(), X[seats, 1].max()
    y_mid, y_kern = 0.5 * (y0 + y1), KERN_HALF_WIDTH_FRACTION * (y1 - y0)
    # each element's width fraction outside the kern (a mesh-independent strip: its
    # bearing is the element columns' in parallel, E times width)
    lo, hi = Xe[:, :, 1].min(axis=1), Xe[:, :, 1].max(axis=1)
    inside = np.clip(np.minimum(hi, y_mid + y_kern) - np.maximum(lo, y_mid - y_kern), 0.0, None)
    f_toe = 1.0 - inside / (hi - lo)

    def loosen(D):
        D = D.copy()
        D[:, 4, 4] *= 1 - s
        D[:, 5, 5] *= 1 - s
        return D * (1.0 - s * f_toe)[:, None, None]
    params = dict(sleeper=sleeper, severity=s, rail=rail, kern_width_m=float(2 * y_kern), seat_width_m=float(y1 - y0))
    change = _element_change(model, el, loosen, "loose_fastening", params)
    clips = getattr(model, "clips", None)
    if clips is None or len(clips) == 0:
        return change
    mine = clips[(clips.sleeper == sleeper) & (clips.rail == rail_part(model, rail).key)]
    if mine.empty:
        return change
    a = np.searchsorted(change.dofs, mine.dof_rail.to_numpy())
    b = np.searchsorted(change.dofs, mine.dof_seat.to_numpy())
    for d, i in ((mine.dof_rail.to_numpy(), a), (mine.dof_seat.to_numpy(), b)):
        if np.any(i >= len(change.dofs)) or np.any(change.dofs[np.minimum(i, len(change.dofs) - 1)] != d):
            raise ValueError(f"loose_fastening: clamp DOFs at sleeper {sleeper} lie outside its railpad layer")
    dK = change.dK_N_per_m.copy()
    k = s * mine.k_N_per_m.to_numpy()
    np.add.at(dK, (a, a), -k)
    np.add.at(dK, (b, b), -k)
    np.add.at(dK, (a, b), k)
    np.add.at(dK, (b, a), k)
    return StiffnessChange(change.kind, change.params, change.dofs, dK, change.dC_N_s_per_m, change.element_ids,
                           recurring_dofs=True)


def voided_sleeper_fault(model, sleeper: int, severity: float) -> StiffnessChange:
    """Hanging / voided sleeper: ballast springs and dashpots of one sleeper scaled by
    1 - severity (1: the sleeper hangs from the rails).

    The ballast springs are the diagonal of K (and C) at the ``sleeper_bottom`` nodes of
    that sleeper beyond the element contributions.
    """
    s = _severity(severity)
    mesh = model.mesh
    X = mesh.nodes_m
    x0, half = _seat_x(model, sleeper)
    bot = named_nodes(model, "sleeper_bottom")
    bot = bot[np.abs(X[bot, 0] - x0) < half]
    dofs = (3 * bot[:, None] + np.arange(3)).reshape(-1)
    touch = np.flatnonzero(np.isin(mesh.elements, bot).any(axis=1))
    E, nu, _, beta = material_arrays(mesh, model.materials)
    Xe = mesh.nodes_m[mesh.elements[touch]]
    Ke = element_stiffness(Xe, hex8.isotropic_elasticity(E[touch], nu[touch]))
    edofs = element_dofs(mesh.elements[touch])
    diag_k = np.zeros(mesh.n_dof)
    diag_c = np.zeros(mesh.n_dof)
    kd = np.einsum("eii->ei", Ke)
    np.add.at(diag_k, edofs, kd)
    np.add.at(diag_c, edofs, kd * beta[touch][:, None])
    k_spring = np.asarray(model.K.diagonal())[dofs] - diag_k[dofs]
    c_spring = np.asarray(model.C.diagonal())[dofs] - diag_c[dofs]
    scale = max(np.abs(diag_k[dofs]).max(), 1.0)
    k_spring = np.where(np.abs(k_spring) > 1e-9 * scale, k_spring, 0.0)
    c_spring = np.where(np.abs(c_spring) > 1e-9 * max(np.abs(c_spring).max(), 1e-300), c_spring, 0.0)
    keep = (k_spring != 0) | (c_spring != 0)
    if not keep.any():
        raise ValueError(f"voided_sleeper: no ballast springs found under sleeper {sleeper}")
    d = dofs[keep]
    o = np.argsort(d)
    params = dict(sleeper=sleeper, severity=s)
    return StiffnessChange("voided_sleeper", params, d[o], np.diag(-s * k_spring[keep][o]),
                           np.diag(-s * c_spring[keep][o]))


def crack_rail(model, rail, x_m: float):
    """The FE rail body a switch-rail crack on ``rail`` at ``x_m`` goes in: the planed
    switch rail where the model has one on that side and its running surface covers
    x_m (the crack is in the switch rail's head), else ``rail`` itself."""
    sw = getattr(model, "switch_rail", None)
    if rail == "switch" or sw is None or int(sw["rail"]) != rail:
        return rail
    part = rail_part(model, "switch")
    return "switch" if part.running_x_min_m <= x_m <= part.station_x_m[-1] else rail


@structural_change_of("switch_rail_crack")
def _crack(model, p):
    return crack_fault(model, p.location_m, depth_m=p.depth_m, length_m=p.size_m, severity=p.severity,
                       rail=crack_rail(model, p.rail, p.location_m))


@structural_change_of("transverse_crack")
def _transverse_crack(model, p):
    return transverse_crack_fault(model, p.location_m, p.severity, rail=crack_rail(model, p.rail, p.location_m))


@structural_change_of("pad_deterioration")
def _pad(model, p):
    return pad_fault(model, nearest_sleeper(model, p.location_m), p.severity, rail=p.rail)


@structural_change_of("loose_fastening")
def _loose(model, p):
    return loose_fastening_fault(model, nearest_sleeper(model, p.location_m), p.severity, rail=p.rail)


@structural_change_of("voided_sleeper")
def _void(model, p):
    return voided_sleeper_fault(model, nearest_sleeper(model, p.location_m), p.severity)
