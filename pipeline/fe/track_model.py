"""The calibrated 3-D FE model of the track around a hotspot.

Geometry (local frame of the FE region): x along the track (the layout's x, bearers
square to it; the route's curvature over the region is neglected), y lateral (to the
left), z up with z = 0 at the rail-foot bottom. Rail 0 lies at y = +(gauge/2 + 36 mm),
rail 1 at y = -(gauge/2 + 36 mm), as in :mod:`pipeline.track.dynamics`. The rails stand
upright (the 1:40 cant is not modelled).

Parts, all 8-node hexahedra with incompatible modes (:mod:`pipeline.fe.hex8`), or with
``element_order=2`` all 20-node serendipity hexahedra (:mod:`pipeline.fe.hex20`, the same
mesh with a node on every edge midpoint, so conforming everywhere; they do not lose
their bending accuracy on the distorted cells of the rail sections as the
incompatible-mode element does, tests/fe/test_hex20.py):

- both rails as solid 60E1, the rail the hotspot is on meshed with
  ``fe.section_element_size_m``, the other with ``fe.far_rail_section_element_size_m``;
  extruded along x with the element length graded from ``fe.length_element_min_m`` at
  the centre to ``fe.length_element_max_m``, stations forced at pad edges, sleeper
  centres and mid-spans;
- per rail seat a railpad (footprint: the flat part of the rail-foot bottom, 146 mm for
  60E1 at any section element size, times the pad length, conforming with the rail's
  nodes), a steel baseplate and a baseplate pad;
- per sleeper a concrete block of the plain-line sleeper's length, width and depth whose
  density gives the route's share of the bearer mass (as the MBS track,
  :func:`pipeline.track.model.route_supports`);
- per rail seat of rails 0 and 1 the fastening's clamps (:func:`fastening_clips`): a
  vertical two-node spring at each rail-foot toe (field and gauge edge of the seat)
  from the rail foot to the baseplate under it, k = 2 x 10 kN / 13 mm per clamp
  (:data:`CLIP_STIFFNESS_N_PER_M`), in parallel with the railpad; a loose fastening
  (:func:`pipeline.faults.structural.loose_fastening_fault`) removes them;
- ballast as grounded springs and dashpots: the per-sleeper MBS vertical stiffness
  divided among the sleeper's bottom nodes (z) by tributary area (a uniform bed,
  independent of the mesh), the lateral stiffness among the
  nodes of its two side faces (the crib faces, normal to x; y). The MBS track has no
  longitudinal DOF; the FE needs one, so the bottom nodes also get the lateral value in
  x. Dashpots c = η_b·k/ω_b with ω_b the MBS track's time-domain ballast reference
  frequency (the same dashpots as the exudyn track, :mod:`pipeline.fe.calibration`).

Switch panel (``fe.switch_rail``, centre between toe and heel of the layout's switch
slices on ``config.scenario.route``): the planed switch rail (:mod:`pipeline.fe.switch_rail`)
beside the stock rail of its side (:func:`switch_side_rail`, the rule of the MBS contact
tables), which moves towards the field by the head width at the centre
(:func:`pipeline.contact.profiles.switch_station_parts` without an offset), with the
section of the rail it belongs to. This keeps the stock rail against the planed face all
along the region; the MBS puts it at the layout's offset from the route's gauge line
(:func:`pipeline.track.turnout.stock_rail_offset_m`, which exceeds the head width from
~4.4 m past the toe on the default turnout, where the real switch rail has left the stock
rail): on the closed side beyond that the FE's stock rail is closer to the switch rail
than the MBS's (by 59 mm at 6.5 m; its effect on the FE not studied). The switch rail's
running surface is where its head is at least :func:`pipeline.track.switch_rail_section.min_head_width_m` wide; toe-side of that its body
continues to the region's end (or the toe) with the head clamped to that width (not
loaded by the wheel; it carries the bending moment the real blade carries there, where
a free cut would make the rail under the wheel ~3x too soft). It rests, through a
thin pad where the real blade slides, on a steel slide chair per rail seat (a block
gauge-side of the stock rail's foot edge and a shelf over the stock foot flange to under
the switch web) standing on the stock rail's baseplate. The seat is the MBS two-beam
track's (:mod:`pipeline.track.switch_panel`): the stock railpad and the chair pad carry
their shares of the railpad stiffness (E = k_share·L/A), and a second calibration stage
scales the two moduli so that the seat on a rigid sleeper has the MBS seat's flexibility
for a load on each rail alone. Switch and stock rail are not tied (no contact at the
planed face).

Rail ends: non-reflecting viscous boundary (Lysmer & Kuhlemeyer 1969) on both end
faces of each rail: dashpots ρ·c_p·a on the normal (x) and ρ·c_s·a on the tangential
DOFs of each end-face node, a its tributary area. They absorb the axial and shear waves
exactly at normal incidence and most of the bending-wave energy; with the supports'
damping over 6 bays each side the end reflections at the centre are small
(tests/fe/test_track_model.py compares against a longer model).

Damping: C = Σ_m β_m K_m (β = η/ω_i on the pad materials, 0 on steel and concrete) +
ballast dashpots + end dashpots.

Build (:func:`build_track_fe`) in three steps: :func:`mesh_track_fe` (geometry only,
a :class:`TrackMesh`), :func:`calibrate_track_fe` (pad moduli, seat calibration,
Rayleigh β, sleeper densities, ballast reference: :class:`TrackMaterials`),
:func:`assemble_track_fe` (K, M, the damping parts, the :class:`TrackFEModel` with its
typed :class:`Calibration` record, fe/calibration.json's model part). The model's C is
always composed from its parts at its β (:class:`TrackParts`); a change of C is an
explicit :class:`DampingChange`.

Mesh quality limits (checked on build, :data:`QUALITY_LIMITS`): det J > 0 at every
Gauss point (not inverted), scaled Jacobian >= 0.5 (not badly skewed), edge aspect
ratio <= 50 (the smallest rail-section cells, 2.5 mm at the foot fillets, against 100 mm
along the rail: incompatible-mode hexahedra bend exactly along their long side).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import scipy.sparse as sp
from scipy.spatial import cKDTree

from pipeline.fe import crossing_fe, hex8
from pipeline.fe import switch_rail as swr
from pipeline.fe.assembly import Material, assemble, face_load, rayleigh_beta, spring_matrix
from pipeline.fe.mesh import (HexMesh, QuadMesh, dofs, graded_spacing, merge_coincident_nodes, mesh_quality,
                               quadratic_mesh)
from pipeline.fe.reference import reference_receptance_table, track_resonances_hz
from pipeline.fe.section_mesh import polygon_second_moments, rail_section_quads
from pipeline.fe.sliced_modal import MODAL_RANGES, MODAL_TOLERANCE, sliced_modal
from pipeline.fe.solve import ModalBasis, StaticSolver, modal
from pipeline.track import switch_rail_section as srs
from pipeline.track.model import route_supports
from pipeline.track.switch_panel import closed_switch_rail_index, seat_flexibility_m_per_N, switch_share
from pipeline.track.section import rail_section

__all__ = ["ELEMENT_ORDERS", "TrackFEModel", "Calibration", "TrackParts", "DampingChange", "TrackMesh", "TrackMaterials",
           "RailpadCalibration", "BaseplatePadCalibration", "SeatCalibration", "SeatIteration",
           "SleeperCalibration", "RailEnds", "MeshRecord", "SwitchRailCalibration", "ChairSeatCalibration", "ChairSeatIteration",
           "build_track_fe", "mesh_track_fe", "calibrate_track_fe", "assemble_track_fe", "pad_modulus_Pa",
           "seat_stiffness_N_per_m", "select_sleepers", "grid_block", "QUALITY_LIMITS", "switch_side_rail",
           "DEFAULT_ETA", "PAD_DAMPING_ETA", "PAD_DAMPING_DECLARED", "declared_pad_beta_s", "MATERIAL_NAMES", "CHAIR_CLEARANCE_M", "CHAIR_PAD_THICKNESS_M", "SHELF_BOTTOM_Z_M",
           "RIGID_SLEEPER_YOUNG_SCALE", "CLIP_STIFFNESS_N_PER_M", "fastening_clips", "two_node_springs"]

#: ``element_order`` of :func:`build_track_fe`: 1, 8-node incompatible-mode hexahedra
#: (:mod:`pipeline.fe.hex8`); 2, 20-node serendipity hexahedra everywhere
#: (:mod:`pipeline.fe.hex20`, conforming; the mesh is the order-1 mesh with mid-edge nodes).
ELEMENT_ORDERS = {1: "hex8 incompatible modes (C3D8I)", 2: "hex20 serendipity (C3D20)"}
#: Mesh quality limits checked on build.
QUALITY_LIMITS = {"min_detJ_gauss": 0.0, "min_scaled_jacobian": 0.5, "max_aspect_ratio": 50.0}
#: Pad loss factor used when neither ``eta`` nor ``fe.eta`` is given and no study is run
#: (the value the paper's sensitivity study found best).
DEFAULT_ETA = 0.5
#: ``Calibration.pad_damping`` of a model whose pad β comes from a loss factor η (fe.eta,
#: the η study or :meth:`TrackFEModel.with_eta`), and of one built with the declared dashpot.
PAD_DAMPING_ETA = "eta: beta = eta / omega_pad"
PAD_DAMPING_DECLARED = ("declared: beta = c/k of the rail seat's declared dashpot "
                        "(track.railpad and track.baseplate_pad damping_N_s_per_m and stiffness_N_per_m "
                        "in series, TrackConfig.rail_seat_damping_N_s_per_m), the MBS track's time constant")
#: Young's modulus multiplier of the FE sleeper blocks with ``fe.sleeper_model = "rigid"``.
RIGID_SLEEPER_YOUNG_SCALE = 10.0

#: Vertical stiffness of one fastening clamp at its rail-foot toe, N/m: two spring arms
#: of ~10 kN toe load each at ~13 mm spring deflection (Vossloh System W 14 / Skl 14
#: tension clamp, product information "Rail fastening system for concrete sleepers
#: System W 14", Vossloh Fastening Systems, 07.12: "a spring deflection of approx.
#: 13 mm and a toe load of approx. 2x10 kN"); Pandrol e-clips are of the same order
#: (toe load 8.5-14 kN per clip). About 0.5 % of the railpad's 600 MN/m: the clamp holds
#: the rail down (preload), it carries little of the wheel load.
CLIP_STIFFNESS_N_PER_M = 2 * 10.0e3 / 13.0e-3

#: Material ids 0..3; sleeper j has material id 4 + j.
MATERIAL_NAMES = ("rail", "railpad", "baseplate", "baseplate_pad")
_RAIL, _RAILPAD, _BASEPLATE, _BPAD, _SLEEPER0 = 0, 1, 2, 3, 4
_QUALITY_OFF = False
#: Mesh the switch rail's body toe-side of its running surface (the "stub", see
#: _switch_plan). False only to measure the free cut it replaces (tests, studies).
_SWITCH_STUB = True


@dataclass(frozen=True)
class SeatIteration:
    """One secant step of a seat calibration: pad modulus scale and the FE seat's
    stiffness at it, N/m."""

    scale: float
    k_N_per_m: float


@dataclass(frozen=True)
class RailpadCalibration:
    """The railpads as calibrated (E = k L / A on the as-meshed footprint of each rail,
    times the seat calibration's scale); per-rail values are (rail 0, rail 1)."""

    stiffness_N_per_m: float
    thickness_m: float
    length_m: float
    nominal_width_m: float
    meshed_width_m: tuple
    meshed_area_m2: tuple
    young_kLA_Pa: tuple
    young_Pa: tuple
    poisson: float
    shear_stiffness_N_per_m: tuple
    mbs_lateral_stiffness_N_per_m: float


@dataclass(frozen=True)
class BaseplatePadCalibration:
    """The baseplate pads as calibrated (E = k L / A, times the seat calibration's scale)."""

    stiffness_N_per_m: float
    thickness_m: float
    area_m2: float
    young_kLA_Pa: float
    young_Pa: float
    poisson: float
    shear_stiffness_N_per_m: float
    mbs_lateral_stiffness_N_per_m: float


@dataclass(frozen=True)
class SeatCalibration:
    """The plain rail seat's calibration: both pad moduli scaled by ``pad_modulus_scale``
    so that one assembled FE seat on a rigid sleeper has the MBS rail-seat stiffness."""

    enabled: bool
    pad_modulus_scale: float
    target_rail_seat_stiffness_N_per_m: float
    iterations: tuple          # of SeatIteration
    method: str


@dataclass(frozen=True)
class SleeperCalibration:
    """Per sleeper of the region (layout order): position, the route's share of the
    bearer mass and ballast (:func:`pipeline.track.model.route_supports`, both rail
    seats), the block density giving that mass, and the ballast dashpots' reference."""

    x_m: tuple
    mass_kg: tuple
    density_kg_per_m3: tuple
    ballast_vertical_N_per_m: tuple
    ballast_lateral_N_per_m: tuple
    ballast_c_over_k_s: float
    ballast_dashpot_note: str
    layout_sleeper_ids: tuple


@dataclass(frozen=True)
class RailEnds:
    """The non-reflecting boundary on the rail end faces (:func:`_end_dashpots`)."""

    treatment: str
    c_p_m_per_s: float
    c_s_m_per_s: float
    end_face_area_total_m2: float


@dataclass(frozen=True)
class MeshRecord:
    """Size and quality of the assembled mesh (quality per :func:`pipeline.fe.mesh_quality`)."""

    n_nodes: int
    n_elements: int
    n_dof: int
    section_element_size_m: tuple
    rail_section_nodes: tuple
    n_rail_stations: int
    x_range_m: tuple
    quality: dict
    quality_limits: dict
    element: str = ELEMENT_ORDERS[1]


@dataclass(frozen=True)
class ChairSeatIteration:
    """One evaluation of the chair-seat calibration: the two pad scales and the seat's
    flexibility for a load on the stock rail, on the switch rail, and their coupling."""

    scales: tuple
    flexibility_stock_m_per_N: float
    flexibility_switch_m_per_N: float
    flexibility_coupling_m_per_N: float


@dataclass(frozen=True)
class ChairSeatCalibration:
    """The second seat-calibration stage of the switch panel (slide-chair seats)."""

    seat: int | None
    railpad_modulus_scale: float
    chair_pad_modulus_scale: float
    iterations: tuple          # of ChairSeatIteration
    target_flexibility_m_per_N: tuple | None
    method: str


@dataclass(frozen=True)
class SwitchRailCalibration:
    """The planed switch rail of the switch panel and its slide-chair seats (per-seat
    moduli keyed by the seat index as a string, as in fe/calibration.json)."""

    rail: int
    stock_shift_m: float
    x_range_m: tuple
    running_x_min_m: float
    min_head_width_m: float
    section_nodes: int
    chair_seats: tuple
    chair_seat_railpad_young_kLA_Pa: dict
    chair_seat_railpad_young_Pa: dict
    chair_pad_young_kLA_Pa: dict
    chair_pad_young_Pa: dict
    chair_seat_calibration: ChairSeatCalibration
    body: str
    seats: str
    #: "switch" (the planed switch rail) or "crossing" (the crossing nose in its slot,
    #: :mod:`pipeline.fe.crossing_fe`; stock_shift_m is then the wing rail's shift)
    kind: str = "switch"


@dataclass(frozen=True)
class Calibration:
    """Every value the build derived, with its inputs: the model part of
    fe/calibration.json (:meth:`to_dict`, same keys and order).

    ``eta`` / ``pad_beta_s`` / ``pad_zeta_at_omega_pad`` are the pad damping the model's
    C is built with (β = η / ω_pad, ζ(ω_pad) = β ω_pad / 2; :meth:`with_eta`); the
    resonances and ω are those of the MBS plain-line reference receptance
    (:mod:`pipeline.fe.reference`). ``pad_damping`` says where β came from
    (:data:`PAD_DAMPING_DECLARED` or :data:`PAD_DAMPING_ETA`). Reference for the whole
    calibration: :mod:`pipeline.fe.calibration`.
    """

    eta: float
    pad_beta_s: float
    pad_zeta_at_omega_pad: float
    reference_full_track_resonance_hz: float
    reference_rail_on_pad_resonance_hz: float
    omega_pad_rad_per_s: float
    omega_track_rad_per_s: float
    rail_seat_stiffness_N_per_m: float
    railpad: RailpadCalibration
    baseplate_pad: BaseplatePadCalibration
    seat_calibration: SeatCalibration
    series_pads: str
    sleepers: SleeperCalibration
    rail_ends: RailEnds
    mesh: MeshRecord
    modes_max_frequency_hz: float
    sleeper_model: str
    sleeper_young_Pa: float
    centre_x_m: float
    hotspot_rail: int
    route: str
    switch_rail: SwitchRailCalibration | None = None
    pad_damping: str = PAD_DAMPING_ETA

    def with_eta(self, eta: float) -> "Calibration":
        """The same calibration with pad loss factor ``eta``: β = η / ω_pad (s) and the
        damping ratio at ω_pad, β ω_pad / 2 (Rayleigh, :func:`rayleigh_beta`)."""
        beta = rayleigh_beta(eta, self.omega_pad_rad_per_s)
        return dataclasses.replace(self, eta=float(eta), pad_beta_s=beta,
                                   pad_zeta_at_omega_pad=beta * self.omega_pad_rad_per_s / 2,
                                   pad_damping=PAD_DAMPING_ETA)

    def to_dict(self) -> dict:
        """The record as fe/calibration.json holds it: nested dicts in field order, no
        ``switch_rail`` key outside the switch panel."""
        d = dataclasses.asdict(self)
        if d["switch_rail"] is None:
            del d["switch_rail"]
        elif d["switch_rail"].pop("kind") == "crossing":
            # the crossing nose in the switch rail's slot: named as what it is
            d = {("crossing_nose" if k == "switch_rail" else k): v for k, v in d.items()}
        return d


@dataclass(frozen=True)
class TrackParts:
    """The assembled matrices the damping and the deck export are composed of: pad
    stiffness K_pad (N/m; the pads' damping is β K_pad), ballast springs (N/m) and
    dashpots (N s/m), the rail ends' dashpots (N s/m), the fastening clamps' two-node
    springs (N/m, undamped; None on a model built without them); csr (n_dof, n_dof)."""

    K_pad: sp.csr_matrix
    K_ballast: sp.csr_matrix
    C_ballast: sp.csr_matrix
    C_ends: sp.csr_matrix
    K_clips: sp.csr_matrix | None = None

    def damping(self, pad_beta_s: float) -> sp.csr_matrix:
        """C = β K_pad + C_ballast + C_ends, N s/m."""
        return (pad_beta_s * self.K_pad + self.C_ballast + self.C_ends).tocsr()


@dataclass(frozen=True)
class DampingChange:
    """An explicit change of a track model's damping (a fault's, a study's): C gains
    ``matrix`` (N s/m, csr) on top of β K_pad + C_ballast + C_ends. ``description``
    says what made it."""

    matrix: sp.csr_matrix
    description: str


@dataclass(frozen=True)
class TrackFEModel:
    """Assembled FE track model.

    Attributes
    ----------
    mesh : HexMesh
        With node sets (see :attr:`node_sets`).
    materials : list of Material
        Indexed by ``mesh.material_ids`` (0 rail, 1 railpad, 2 baseplate,
        3 baseplate pad, 4 + j sleeper j).
    K, M : csr_matrix (n_dof, n_dof)
        Stiffness (N/m, incl. ballast springs), consistent mass (kg).
    C : csr_matrix (n_dof, n_dof)
        Damping (N·s/m), not an argument: ``parts.damping(calibration.pad_beta_s)``
        plus the :attr:`damping_change` if there is one (:meth:`with_damping_change`).
    n_dof : int
    fixed_dofs : ndarray of int
        Constrained DOFs (none: the ballast springs hold the model).
    element_sets : dict of str -> ndarray of int
        "rail{r}", "railpad", "baseplate", "baseplate_pad", "sleeper", and per seat
        "railpad{r}_s{j}", "baseplate{r}_s{j}", "baseplate_pad{r}_s{j}", "sleeper{j}".
    sleeper_x_m : ndarray (n_sleepers,)
    rail_y_m : ndarray (2,)
    centre_x_m : float
    hotspot_rail : int
    calibration : Calibration
        Every derived value with its inputs, the pad damping (η, β) included.
    rail_station_x_m : tuple of 2 arrays
        Extrusion stations of each rail, m.
    rail_station_nodes : tuple of 2 int arrays (n_stations, n_section_nodes)
        Node number of section node k at station i of rail r.
    rail_section_weights : tuple of 2 arrays (n_section_nodes,)
        Share of the section area per section node (sums to 1): weights of a
        section-averaged load or response.
    ballast : DataFrame
        One row per grounded spring: sleeper, node, dof, direction, k_N_per_m, c_N_s_per_m.
    parts : TrackParts
        K_pad (C_pad = β·K_pad), K_ballast, C_ballast, C_ends.
    reference_tables : dict of DataFrame
        The MBS reference receptances the model was calibrated with: "hysteretic"
        (frequency domain) and "viscous" (the MBS track's time-domain damping).
    switch_rail : dict or None
        None outside the switch panel. In it (:func:`build_track_fe`, ``fe.switch_rail``):
        "rail" (the side r whose stock rail it lies beside), "station_x_m" (m; every
        station of the region toe to heel inside the switch slices, the stub included),
        "station_nodes" (n_stations, n_section_nodes), "section_weights",
        "head_width_m" (as meshed: clamped to the minimum head width on the stub) and
        "height_below_stock_m" per station (m), "stock_shift_m", "running_x_min_m" (m:
        the first station where the layout's head is at least the minimum head width;
        the wheel runs on the switch rail from there, the stub toe-side of it is body
        only); node sets "switch_rail_running_top", "switch_rail_foot_bottom",
        "switch_rail_web_neutral_axis", "switch_rail_head_side_gauge",
        "switch_rail_head_side_field" (the planed face), "switch_rail_end_min/max";
        element sets "switch_rail", "slide_chair", "slide_chair_s{j}", "chair_pad_s{j}".
    damping_change : DampingChange or None
        The explicit record of a damping that is not the calibrated composition; None
        for the model as built (and :meth:`with_eta`).
    clips : DataFrame or None
        The fastening clamps (:func:`fastening_clips`), one row per two-node spring:
        sleeper, rail, toe ("field"/"gauge"), node_rail, node_seat, dof_rail,
        dof_seat, k_N_per_m; their stiffness is in K (``parts.K_clips``). None on a
        model built without them.
    """

    mesh: HexMesh
    materials: list
    K: sp.csr_matrix
    M: sp.csr_matrix
    n_dof: int
    fixed_dofs: np.ndarray
    element_sets: dict
    sleeper_x_m: np.ndarray
    rail_y_m: np.ndarray
    centre_x_m: float
    hotspot_rail: int
    calibration: Calibration
    rail_station_x_m: tuple
    rail_station_nodes: tuple
    rail_section_weights: tuple
    ballast: pd.DataFrame
    parts: TrackParts = field(repr=False)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)
    reference_tables: dict = field(default_factory=dict, repr=False, compare=False)
    switch_rail: dict | None = field(default=None, repr=False, compare=False)
    damping_change: DampingChange | None = field(default=None, repr=False, compare=False)
    clips: pd.DataFrame | None = field(default=None, repr=False, compare=False)
    C: sp.csr_matrix = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        C = self.parts.damping(self.calibration.pad_beta_s)
        if self.damping_change is not None:
            C = (C + self.damping_change.matrix).tocsr()
        object.__setattr__(self, "C", C)

    @property
    def node_sets(self) -> dict:
        """Named node sets: "rail{r}_running_top" (sorted by x), "rail{r}_foot_bottom",
        "rail{r}_web_neutral_axis" (both faces), "rail{r}_head_side_gauge",
        "rail{r}_head_side_field", "rail{r}_end_min", "rail{r}_end_max", "sleeper_top",
        "sleeper_bottom", "sleeper{j}_bottom"; in the switch panel also "switch_rail_*"
        (see :attr:`switch_rail`)."""
        return self.mesh.node_sets

    @property
    def eta(self) -> float:
        """Pad loss factor the damping was built with."""
        return float(self.calibration.eta)

    @property
    def modes_max_frequency_hz(self) -> float:
        """Default modal cut-off of :meth:`modal_basis` (``fe.modes_max_frequency_hz``), Hz."""
        return self.calibration.modes_max_frequency_hz

    def with_eta(self, eta: float) -> "TrackFEModel":
        """The same model with pad damping β = η/ω_i (K, M and cached K/M factorisations
        and modal bases are shared)."""
        cal = self.calibration.with_eta(eta)
        beta = cal.pad_beta_s
        # every pad material (the only damped ones: C = beta K_pad), the per-seat switch
        # and rail-1 pads included: a fault's dC = beta_material dK must remove the
        # damping the pad has, or a stiffness loss turns C indefinite
        mats = [dataclasses.replace(m, beta_s=beta) if m.beta_s > 0 else m for m in self.materials]
        return dataclasses.replace(self, materials=mats, calibration=cal, _cache=self._cache)

    def with_damping_change(self, change: DampingChange) -> "TrackFEModel":
        """The same model with C = β K_pad + C_ballast + C_ends + ``change.matrix``
        (K, M and their cached factorisations and bases are shared)."""
        return dataclasses.replace(self, damping_change=change, _cache=self._cache)

    def static_solver(self) -> StaticSolver:
        """Factorised K (cached): static solves and residual flexibility."""
        if "static" not in self._cache:
            self._cache["static"] = StaticSolver(self.K, self.fixed_dofs)
        return self._cache["static"]

    def modal_basis(self, f_max_hz: float | None = None, n_modes: int | None = None) -> ModalBasis:
        """Undamped modes up to ``f_max_hz`` (default ``fe.modes_max_frequency_hz``) or
        the first ``n_modes`` (cached; shift-invert Lanczos in slices, :func:`pipeline.fe.sliced_modal.sliced_modal`)."""
        if n_modes is None and f_max_hz is None:
            f_max_hz = self.modes_max_frequency_hz
        key = ("modal", f_max_hz, n_modes)
        if key not in self._cache:
            self._cache[key] = _modal(self, f_max_hz, n_modes)
        return self._cache[key]

    def modal_damping_matrix(self, basis: ModalBasis) -> np.ndarray:
        """Φᵀ C Φ of a mass-normalised basis, (n_modes, n_modes), 1/s.

        C = β·K_pad + C_ballast + C_ends: Φᵀ K_pad Φ and Φᵀ (C_ballast + C_ends) Φ are
        projected once per basis (cached, shared by :meth:`with_eta`), so another η costs
        one (n_modes, n_modes) sum; a :attr:`damping_change` adds Φᵀ ΔC Φ."""
        key = ("modal_damping_parts", id(basis))
        if key not in self._cache or self._cache[key][0] is not basis:
            phi = basis.modes
            rest = (self.parts.C_ballast + self.parts.C_ends).tocsr()
            self._cache[key] = (basis, _projected(self.parts.K_pad, phi), _projected(rest, phi))
        _, kp, rest = self._cache[key]
        out = self.calibration.pad_beta_s * kp + rest
        if self.damping_change is not None:
            out = out + basis.modes.T @ (self.damping_change.matrix @ basis.modes)
        return out

    def receptance_points_m(self) -> tuple[float, float]:
        """(x over the sleeper nearest the centre, x at the mid-span after it), m."""
        j = int(np.argmin(np.abs(self.sleeper_x_m - self.centre_x_m)))
        j = min(j, len(self.sleeper_x_m) - 2)
        return float(self.sleeper_x_m[j]), float(0.5 * (self.sleeper_x_m[j] + self.sleeper_x_m[j + 1]))

    def station_index(self, rail: int, x_m: float) -> int:
        """Index of the extrusion station of ``rail`` nearest to x_m."""
        return int(np.argmin(np.abs(self.rail_station_x_m[rail] - x_m)))


def _projected(A, phi: np.ndarray) -> np.ndarray:
    """Φᵀ A Φ for a sparse symmetric A that couples only a few DOFs (the pads, the
    ballast and the rail ends): the product over A's nonzero rows and columns only, the
    rest of Φ contributes exact zeros (the pads are about a tenth of the DOFs)."""
    A = sp.csr_matrix(A)
    used = np.flatnonzero(np.diff(A.indptr) > 0)
    if used.size == 0:
        return np.zeros((phi.shape[1], phi.shape[1]))
    Au = A[used][:, used]
    pu = np.ascontiguousarray(phi[used])
    return pu.T @ (Au @ pu)


def _modal(model: TrackFEModel, f_max_hz, n_modes) -> ModalBasis:
    if n_modes is not None:
        return modal(model.K, model.M, n_modes=n_modes, fixed_dofs=model.fixed_dofs)
    return sliced_modal(model.K, model.M, f_max_hz, tol=MODAL_TOLERANCE, ranges=MODAL_RANGES)


def grid_block(x_m, y_m, z_m, material_id: int) -> HexMesh:
    """Structured hexahedral block on the tensor grid x × y × z.

    Parameters
    ----------
    x_m, y_m, z_m : arrays
        Strictly increasing node coordinates along each axis, m.
    material_id : int

    Returns
    -------
    HexMesh
        Node (i, j, k) is number (k·n_y + j)·n_x + i; element node order of
        :mod:`pipeline.fe.hex8`.
    """
    axes = [np.asarray(a, dtype=float) for a in (x_m, y_m, z_m)]
    for name, a in zip(("x_m", "y_m", "z_m"), axes):
        if a.ndim != 1 or len(a) < 2 or np.any(np.diff(a) <= 0):
            raise ValueError(f"{name} must be strictly increasing with >= 2 values, got {a}")
    nx, ny, nz = (len(a) for a in axes)
    Z, Y, X = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    nodes = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    k, j, i = np.meshgrid(np.arange(nz - 1), np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
    n0 = ((k * ny + j) * nx + i).ravel()
    lo = np.column_stack([n0, n0 + 1, n0 + nx + 1, n0 + nx])
    el = np.hstack([lo, lo + nx * ny])
    return HexMesh(nodes, el, np.full(len(el), material_id, dtype=np.int64))


def select_sleepers(sleeper_x_m, centre_x_m: float, n_bays: int) -> np.ndarray:
    """Indices of the n_bays + 1 consecutive sleepers centred on the one nearest centre_x_m."""
    x = np.asarray(sleeper_x_m, dtype=float)
    if len(x) < n_bays + 1:
        raise ValueError(f"n_bays: the layout has {len(x)} sleepers, need n_bays + 1 = {n_bays + 1}")
    if not (x[0] <= centre_x_m <= x[-1]):
        raise ValueError(f"centre_x_m must lie within the sleepers [{x[0]:g}, {x[-1]:g}] m, got {centre_x_m}")
    i = int(np.argmin(np.abs(x - centre_x_m)))
    i0 = int(np.clip(i - n_bays // 2, 0, len(x) - n_bays - 1))
    return np.arange(i0, i0 + n_bays + 1)


def _fill(a: float, b: float, h: float) -> np.ndarray:
    """Points from a to b (both included) with spacing <= h."""
    n = max(1, int(np.ceil((b - a) / h - 1e-9)))
    return np.linspace(a, b, n + 1)


def _grid_with(inner: np.ndarray, lo: float, hi: float, h: float) -> np.ndarray:
    """``inner`` extended to lo and hi with spacing <= h (inner[0] > lo, inner[-1] < hi)."""
    return np.concatenate([_fill(lo, inner[0], h)[:-1], inner, _fill(inner[-1], hi, h)[1:]])


def _rail_stations(x_lo, x_hi, centre, forced, fe) -> np.ndarray:
    """Forced stations, each interval between them split evenly to the local graded size."""
    graded = graded_spacing(x_lo, x_hi, fe.length_element_min_m, fe.length_element_max_m,
                            float(np.clip(centre, x_lo, x_hi)), fe.length_growth)
    forced = np.unique(np.concatenate([[x_lo, x_hi], np.clip(forced, x_lo, x_hi)]))
    mid = 0.5 * (forced[1:] + forced[:-1])
    h = np.interp(mid, 0.5 * (graded[1:] + graded[:-1]), np.diff(graded))
    n = np.maximum(1, np.ceil(np.diff(forced) / h - 0.25).astype(int))
    parts = [forced[i] + np.arange(n[i]) * (forced[i + 1] - forced[i]) / n[i] for i in range(len(n))]
    return np.concatenate(parts + [forced[-1:]])


def _boundary_nodes(q: QuadMesh) -> np.ndarray:
    e = np.sort(np.stack([q.quads, np.roll(q.quads, -1, axis=1)], axis=-1).reshape(-1, 2), axis=1)
    u, c = np.unique(e, axis=0, return_counts=True)
    return np.unique(u[c == 1])


def _section_points(q: QuadMesh, height_m: float, centroid_z_m: float, gauge_sign: float) -> dict:
    """Section node numbers of the named points of a rail section (local y, z)."""
    y, z = q.nodes_m.T
    b = _boundary_nodes(q)
    top = b[np.argmin(np.abs(y[b]) + 10.0 * np.abs(z[b] - height_m))]
    bottom = np.flatnonzero(np.abs(z) < 1e-9)
    web_l = b[(y[b] < 0)][np.argmin(np.abs(z[b[y[b] < 0]] - centroid_z_m))]
    web_r = b[(y[b] > 0)][np.argmin(np.abs(z[b[y[b] > 0]] - centroid_z_m))]
    z_g = height_m - 0.014  # gauge measured 14 mm below the running surface
    side = lambda s: b[s * y[b] > 0][np.argmin(np.abs(z[b[s * y[b] > 0]] - z_g))]
    return {"running_top": np.array([top]), "foot_bottom": bottom,
            "web_neutral_axis": np.array([web_l, web_r]),
            "head_side_gauge": np.array([side(gauge_sign)]),
            "head_side_field": np.array([side(-gauge_sign)])}


def _section_area_weights(q: QuadMesh) -> np.ndarray:
    p = q.nodes_m[q.quads]
    a = 0.5 * np.abs((p[:, 2, 0] - p[:, 0, 0]) * (p[:, 3, 1] - p[:, 1, 1])
                     - (p[:, 3, 0] - p[:, 1, 0]) * (p[:, 2, 1] - p[:, 0, 1]))
    w = np.zeros(len(q.nodes_m))
    np.add.at(w, q.quads.ravel(), np.repeat(a / 4, 4))
    return w / w.sum()


class _Assembler:
    """Collects blocks, element sets and node sets before the coincident-node merge."""

    def __init__(self):
        self.nodes, self.elements, self.mats = [], [], []
        self.n_nodes = self.n_el = 0
        self.element_sets: dict[str, list] = {}
        self.node_sets: dict[str, list] = {}

    def add(self, mesh: HexMesh, set_names=(), material_ids=None) -> int:
        off = self.n_nodes
        self.nodes.append(mesh.nodes_m)
        self.elements.append(mesh.elements + off)
        self.mats.append(mesh.material_ids if material_ids is None else material_ids)
        ids = np.arange(self.n_el, self.n_el + len(mesh.elements))
        for name in set_names:
            self.element_sets.setdefault(name, []).append(ids)
        self.n_nodes += len(mesh.nodes_m)
        self.n_el += len(mesh.elements)
        return off

    def add_nodes(self, name: str, ids) -> None:
        self.node_sets.setdefault(name, []).append(np.asarray(ids, dtype=np.int64))

    def mesh(self) -> HexMesh:
        raw = HexMesh(np.vstack(self.nodes), np.vstack(self.elements), np.concatenate(self.mats),
                      {k: np.concatenate(v) for k, v in self.node_sets.items()})
        self.raw_n_nodes = raw.n_nodes
        return raw


@dataclass(frozen=True)
class TrackMesh:
    """The meshed FE region before materials (:func:`mesh_track_fe`), with what the
    calibration and the assembly need of its geometry. Node numbers are the merged
    mesh's except where noted.

    Attributes
    ----------
    mesh : HexMesh
        Coincident nodes merged, ``*_running_top`` sets sorted by x; material ids 0..3
        by part, 4 + j for sleeper j (the pad materials are assigned by
        :func:`calibrate_track_fe`).
    assembler : _Assembler
        The blocks before the merge: element sets (element numbers are not changed by
        the merge) and the pre-merge node numbering.
    node_map : ndarray of int
        Pre-merge -> merged node numbers.
    centre_x_m : float
    hotspot_rail : int
    sleeper_index : ndarray of int
        Rows of ``layout.sleepers`` in the region.
    sleepers : DataFrame
        Those rows, re-indexed from 0.
    sleeper_x_m : ndarray
    section : RailSection
    rail_y_m : ndarray (2,)
        Nominal rail centre lines (the baseplates'), m.
    rail_centre_y_m : ndarray (2,)
        Meshed rail centre lines (the stock rail of the switch panel moved towards the
        field by the head width), m.
    section_element_size_m : list of 2 floats
    section_quads : list of 2 QuadMesh
    z_railpad_m, z_baseplate_m, z_baseplate_pad_m, z_sleeper_m : ndarray
        Layer coordinates, m (z = 0 at the rail-foot bottom).
    station_x_m : ndarray
        Rail extrusion stations, m.
    x_range_m : (float, float)
    station_nodes : tuple of 2 int arrays (n_stations, n_section_nodes)
    section_weights : tuple of 2 arrays
    seat_y_m : list of 2 arrays
        Lateral node positions of each rail's seat (the flat foot bottom), m.
    railpad_width_m : list of 2 floats
        Meshed railpad width per rail, m.
    seat_grids : dict j -> (x_pad, x_baseplate, [y_baseplate per rail])
    sleeper_nodes : list of (bottom, side) pre-merge node arrays per sleeper
    switch : dict or None
        The switch-rail plan (:func:`_switch_plan`; its "chair_width_m" filled per
        chair seat), None outside the switch panel.
    switch_offset : int or None
        Pre-merge number of the switch rail block's first node.
    element_order : int
        1 (8-node hexahedra) or 2 (20-node: :func:`pipeline.fe.mesh.quadratic_mesh` of
        the merged mesh; pre-merge numbers, station nodes and the assembler's sets refer
        to the corner nodes, which keep their numbers).
    """

    mesh: HexMesh
    assembler: "_Assembler"
    node_map: np.ndarray
    centre_x_m: float
    hotspot_rail: int
    sleeper_index: np.ndarray
    sleepers: pd.DataFrame
    sleeper_x_m: np.ndarray
    section: object
    rail_y_m: np.ndarray
    rail_centre_y_m: np.ndarray
    section_element_size_m: list
    section_quads: list
    z_railpad_m: np.ndarray
    z_baseplate_m: np.ndarray
    z_baseplate_pad_m: np.ndarray
    z_sleeper_m: np.ndarray
    station_x_m: np.ndarray
    x_range_m: tuple
    station_nodes: tuple
    section_weights: tuple
    seat_y_m: list
    railpad_width_m: list
    seat_grids: dict
    sleeper_nodes: list
    switch: dict | None
    switch_offset: int | None
    element_order: int = 1


@dataclass(frozen=True)
class TrackMaterials:
    """What :func:`calibrate_track_fe` derives (SI units): the materials (indexed by
    ``mesh.material_ids``), the mesh with the pad materials assigned, the pad material
    ids (their damping is β K_pad), and the calibration's values, which
    :func:`assemble_track_fe` completes into the :class:`Calibration` record (adding
    the assembly's rail ends and mesh record)."""

    materials: list
    mesh: HexMesh
    pad_material_ids: tuple
    eta: float
    pad_beta_s: float
    reference_full_track_resonance_hz: float
    reference_rail_on_pad_resonance_hz: float
    omega_pad_rad_per_s: float
    omega_track_rad_per_s: float
    rail_seat_stiffness_N_per_m: float
    railpad: RailpadCalibration
    baseplate_pad: BaseplatePadCalibration
    seat_calibration: SeatCalibration
    sleepers: SleeperCalibration
    sleeper_young_Pa: float
    switch_rail: SwitchRailCalibration | None
    reference_receptance: pd.DataFrame = field(repr=False)
    pad_damping: str = PAD_DAMPING_ETA


def build_track_fe(config, layout, centre_x_m: float, *, eta: float | None = None,
                   hotspot_rail: int = 0, element_order: int = 1) -> TrackFEModel:
    """Build and assemble the calibrated FE track model around ``centre_x_m``:
    :func:`mesh_track_fe`, :func:`calibrate_track_fe`, :func:`assemble_track_fe`.

    Parameters
    ----------
    config : Config
        Sections track (rail, pads, baseplate, sleeper, ballast), turnout.sleepers and fe.
    layout : TurnoutLayout
        From :func:`pipeline.track.build_turnout`; its sleepers and the route of
        ``config.scenario.route`` give the per-sleeper mass and ballast.
    centre_x_m : float
        Centre of the FE region along the track, m (within the layout's sleepers).
    eta : float, optional
        Pad loss factor (β = η / ω_pad); default ``config.fe.eta``; if that is not set,
        ``fe.pad_damping = "declared"`` gives β = c/k of the declared rail-seat dashpot
        (:func:`declared_pad_beta_s`), ``"eta_study"`` :data:`DEFAULT_ETA` (the study's
        model then gets its η from :func:`pipeline.fe.calibration.calibrated_track_fe`).
    hotspot_rail : {0, 1}
        Rail meshed with ``fe.section_element_size_m``.
    element_order : {1, 2}
        :data:`ELEMENT_ORDERS`: 8-node incompatible-mode or 20-node serendipity hexahedra.

    Returns
    -------
    TrackFEModel
        Reference for the calibration: :mod:`pipeline.fe.calibration`.
    """
    fe = config.fe
    if hotspot_rail not in (0, 1):
        raise ValueError(f"hotspot_rail must be 0 or 1, got {hotspot_rail}")
    if not np.isfinite(centre_x_m):
        raise ValueError(f"centre_x_m must be finite, got {centre_x_m}")
    eta = fe.eta if eta is None else eta
    if eta is None and fe.pad_damping != "declared":
        eta = DEFAULT_ETA
    if eta is not None:
        eta = float(eta)
        if not eta > 0:
            raise ValueError(f"eta must be > 0, got {eta}")
    _check_seat_dimensions(config.track)
    tm = mesh_track_fe(config, layout, centre_x_m, hotspot_rail=hotspot_rail, element_order=element_order)
    return assemble_track_fe(config, tm, calibrate_track_fe(config, tm, eta))


def _check_seat_dimensions(track) -> None:
    """ValueError unless railpad < baseplate = baseplate pad < sleeper width along x and
    the baseplate pad is as wide as the baseplate (the seat's blocks nest in that order)."""
    rp, bp, bpp, sl = track.railpad, track.baseplate, track.baseplate_pad, track.sleeper
    if bp.length_m <= rp.length_m or bpp.length_m < bp.length_m - 1e-12 or sl.width_m <= bp.length_m:
        raise ValueError(f"track: need railpad length ({rp.length_m}) < baseplate length ({bp.length_m}) "
                         f"= baseplate pad length ({bpp.length_m}) < sleeper width ({sl.width_m})")
    if abs(bpp.width_m - bp.width_m) > 1e-12:
        raise ValueError(f"track.baseplate_pad.width_m ({bpp.width_m}) must equal "
                         f"track.baseplate.width_m ({bp.width_m})")


def mesh_track_fe(config, layout, centre_x_m: float, *, hotspot_rail: int = 0,
                  element_order: int = 1) -> TrackMesh:
    """The FE region's mesh (geometry only, SI units): both rails extruded through the
    graded stations, per rail seat railpad, baseplate and baseplate pad, per sleeper a
    block, in the switch panel the switch rail and its slide chairs; coincident nodes
    merged; with ``element_order`` 2 a mid-edge node on every edge (20-node elements).
    Parameters as :func:`build_track_fe`."""
    if element_order not in ELEMENT_ORDERS:
        raise ValueError(f"element_order must be one of {sorted(ELEMENT_ORDERS)}, got {element_order!r}")
    fe, track = config.fe, config.track
    _check_seat_dimensions(track)
    rp, bp, bpp, sl = track.railpad, track.baseplate, track.baseplate_pad, track.sleeper

    sel = select_sleepers(layout.sleepers.x_m.to_numpy(), centre_x_m, fe.n_bays)
    sleepers = layout.sleepers.iloc[sel].reset_index(drop=True)
    xs = sleepers.x_m.to_numpy(dtype=float)

    section = rail_section(track.rail)
    y_r = track.gauge_m / 2 + section.head_width_m / 2
    rail_y = np.array([y_r, -y_r])
    h_sec = [fe.section_element_size_m if r == hotspot_rail else fe.far_rail_section_element_size_m
             for r in (0, 1)]
    quads = [rail_section_quads(section.outline_m, h, material_id=_RAIL) for h in h_sec]
    z_rp = np.array([-rp.thickness_m, 0.0])
    z_bp = np.array([-rp.thickness_m - bp.thickness_m, -rp.thickness_m])
    z_bpp = np.array([z_bp[0] - bpp.thickness_m, z_bp[0]])
    z_sl = np.linspace(z_bpp[0] - sl.height_m, z_bpp[0], fe.sleeper_layers + 1)

    gaps = np.diff(xs)
    x_lo, x_hi = xs[0] - gaps[0] / 2, xs[-1] + gaps[-1] / 2
    forced = np.concatenate([xs - rp.length_m / 2, xs, xs + rp.length_m / 2, xs[:-1] + gaps / 2])
    x_st = _rail_stations(x_lo, x_hi, centre_x_m, forced, fe)
    h_sub = fe.substructure_element_size_m
    # switch panel: the planed switch rail beside the stock rail of its side, the stock
    # rail moved towards the field by the head width at the centre (switch_station_parts)
    sw = _switch_plan(config, layout, centre_x_m, x_st, h_sec, section) \
        if getattr(fe, "switch_rail", False) else None
    # crossing panel: the nose beside the wing rail, in the switch rail's slot
    # (pipeline.fe.crossing_fe; the wing is the stock rail's role)
    if sw is None and getattr(fe, "crossing_nose", False):
        sw = crossing_fe.crossing_plan(config, layout, centre_x_m, x_st, h_sec, section, planed_rail_block,
                                       CHAIR_CLEARANCE_M)
    rail_c = rail_y.copy()  # rail centre lines (baseplates stay at rail_y)
    if sw is not None:
        rail_c[sw["rail"]] += sw["sign"] * sw["stock_shift_m"]

    A = _Assembler()
    station_nodes, weights, seat_y = [], [], []
    for r in (0, 1):
        q = quads[r]
        ns = len(q.nodes_m)
        off = A.add(_rail_block(q, rail_c[r], x_st), [f"rail{r}"])
        ids = off + np.arange(len(x_st))[:, None] * ns + np.arange(ns)[None, :]
        station_nodes.append(ids)
        weights.append(_section_area_weights(q))
        gauge_sign = -1.0 if rail_y[r] > 0 else 1.0
        for name, k in _section_points(q, section.height_m, section.centroid_m[1], gauge_sign).items():
            A.add_nodes(f"rail{r}_{name}", ids[:, k].ravel())
        A.add_nodes(f"rail{r}_end_min", ids[0])
        A.add_nodes(f"rail{r}_end_max", ids[-1])
        y_bot = np.sort(q.nodes_m[np.abs(q.nodes_m[:, 1]) < 1e-9, 0])
        seat_y.append(y_bot + rail_c[r])
    sw_off = None
    if sw is not None:
        sw_off = A.add(sw["block"], ["switch_rail"])
        sw_ids = sw_off + sw["local_ids"]
        for name, k in sw["points"].items():
            A.add_nodes(f"switch_rail_{name}", sw_ids[:, k].ravel())
        A.add_nodes("switch_rail_end_min", sw_ids[0])
        A.add_nodes("switch_rail_end_max", sw_ids[-1])

    pad_width = [float(s[-1] - s[0]) for s in seat_y]
    if any(w >= bp.width_m for w in pad_width):
        raise ValueError(f"track.baseplate.width_m ({bp.width_m}) must exceed the railpad width {max(pad_width):.4f} m")
    sleeper_nodes, seat_grids = [], {}
    for j, x0 in enumerate(xs):
        xp = x_st[(x_st >= x0 - rp.length_m / 2 - 1e-9) & (x_st <= x0 + rp.length_m / 2 + 1e-9)]
        xb = _grid_with(xp, x0 - bp.length_m / 2, x0 + bp.length_m / 2, h_sub)
        xsl = _grid_with(xb, x0 - sl.width_m / 2, x0 + sl.width_m / 2, h_sub)
        yb = []
        chair = _add_chair(A, sw, j, x0, xp, z_rp, sw_off) if sw is not None else None
        for r in (0, 1):
            seat = seat_y[r] if chair is None or r != sw["rail"] else np.union1d(seat_y[r], chair)
            # (the crossing's baseplates centred under nose and wing: sw["baseplate_shift_m"])
            y_bp = rail_y[r] + (sw["sign"] * sw.get("baseplate_shift_m", 0.0) if sw is not None and r == sw["rail"]
                                else 0.0)
            yb.append(_grid_with(seat, y_bp - bp.width_m / 2, y_bp + bp.width_m / 2, h_sub))
            A.add(grid_block(xp, seat_y[r], z_rp, _RAILPAD), ["railpad", f"railpad{r}_s{j}"])
            A.add(grid_block(xb, yb[r], z_bp, _BASEPLATE), ["baseplate", f"baseplate{r}_s{j}"])
            A.add(grid_block(xb, yb[r], z_bpp, _BPAD), ["baseplate_pad", f"baseplate_pad{r}_s{j}"])
        seat_grids[j] = (xp, xb, yb)
        if yb[1][-1] >= yb[0][0] or sl.length_m / 2 <= yb[0][-1]:
            raise ValueError(f"track.sleeper.length_m ({sl.length_m}) too short for the baseplates at y = ±{y_r:.4f} m")
        ysl = np.concatenate([_fill(-sl.length_m / 2, yb[1][0], 2 * h_sub)[:-1], yb[1],
                              _fill(yb[1][-1], yb[0][0], 2 * h_sub)[1:-1], yb[0],
                              _fill(yb[0][-1], sl.length_m / 2, 2 * h_sub)[1:]])
        blk = grid_block(xsl, ysl, z_sl, _SLEEPER0 + j)
        off = A.add(blk, ["sleeper", f"sleeper{j}"])
        bx, by, bz = blk.nodes_m.T
        bottom = off + np.flatnonzero(bz == z_sl[0])
        side = off + np.flatnonzero((bx == xsl[0]) | (bx == xsl[-1]))
        A.add_nodes("sleeper_top", off + np.flatnonzero(bz == z_sl[-1]))
        A.add_nodes("sleeper_bottom", bottom)
        A.add_nodes(f"sleeper{j}_bottom", bottom)
        A.add_nodes(f"sleeper{j}_side", side)
        sleeper_nodes.append((bottom, side))

    raw = A.mesh()
    mesh = merge_coincident_nodes(raw, tol_m=1e-7)
    inv = _merge_map(raw, mesh)
    station_nodes = tuple(inv[s] for s in station_nodes)
    if element_order == 2:
        mesh = quadratic_mesh(mesh)
    mesh = _sort_running_top(mesh, station_nodes)
    return TrackMesh(mesh=mesh, assembler=A, node_map=inv, centre_x_m=float(centre_x_m),
                     hotspot_rail=hotspot_rail, sleeper_index=sel, sleepers=sleepers, sleeper_x_m=xs,
                     section=section, rail_y_m=rail_y, rail_centre_y_m=rail_c, section_element_size_m=h_sec,
                     section_quads=quads, z_railpad_m=z_rp, z_baseplate_m=z_bp, z_baseplate_pad_m=z_bpp,
                     z_sleeper_m=z_sl, station_x_m=x_st, x_range_m=(x_lo, x_hi), station_nodes=station_nodes,
                     section_weights=tuple(weights), seat_y_m=seat_y, railpad_width_m=pad_width,
                     seat_grids=seat_grids, sleeper_nodes=sleeper_nodes, switch=sw, switch_offset=sw_off,
                     element_order=element_order)


def declared_pad_beta_s(track) -> float:
    """Stiffness-proportional pad damping β (s) of the declared rail-seat dashpot: c/k of
    railpad and baseplate pad in series (``TrackConfig.rail_seat_damping_N_s_per_m`` over
    ``rail_seat_stiffness_N_per_m``), the time constant the MBS track's rail seats use
    vertically and laterally (:mod:`pipeline.track.model`). With C_pad = β K_pad the FE
    seat's dashpot is β times its stiffness, the declared c for the declared k: the FE
    and the MBS track are one damping model (issue 17 point 3). Default track:
    25 kN s/m / 300 MN/m = 8.333e-5 s."""
    c, k = track.rail_seat_damping_N_s_per_m(), track.rail_seat_stiffness_N_per_m()
    if not (k > 0 and c >= 0):
        raise ValueError(f"rail seat stiffness must be > 0 and damping >= 0, got {k:g} N/m, {c:g} N s/m")
    return float(c / k)


def calibrate_track_fe(config, tm: TrackMesh, eta: float | None) -> TrackMaterials:
    """Materials of the meshed region calibrated to the MBS track (reference:
    :mod:`pipeline.fe.calibration`): the MBS plain-line reference's resonances ω_1, ω_i
    and the ballast dashpots' ω_b (:mod:`pipeline.fe.reference`), pad moduli E = k L / A
    on the as-meshed footprints, Rayleigh β = η / ω_i on the pads (``eta`` None: β of the
    declared dashpot, :func:`declared_pad_beta_s`, and η = β ω_i), the seat calibration
    (both pad moduli scaled so that one FE rail seat on a rigid sleeper has the MBS
    rail-seat stiffness) and, in the switch panel, the slide-chair seats' second stage;
    sleeper densities from the route's share of the bearer mass."""
    fe, track = config.fe, config.track
    rp, bp, bpp, sl = track.railpad, track.baseplate, track.baseplate_pad, track.sleeper
    xs, sw, A, mesh = tm.sleeper_x_m, tm.switch, tm.assembler, tm.mesh
    pad_width, centre_x_m = tm.railpad_width_m, tm.centre_x_m
    sup = route_supports(track, tm.sleepers)
    mass_kg = np.broadcast_to(np.asarray(sup.sleeper_mass_kg, float), xs.shape)
    kbv = 2.0 * np.broadcast_to(np.asarray(sup.ballast_vertical_N_per_m, float), xs.shape)
    kbl = 2.0 * np.broadcast_to(np.asarray(sup.ballast_lateral_N_per_m, float), xs.shape)

    ref = reference_receptance_table(config)
    f_track_hz, f_pad_hz = track_resonances_hz(ref)
    omega_1, omega_i = 2 * np.pi * f_track_hz, 2 * np.pi * f_pad_hz
    # ballast dashpots as in the MBS track: the declared c per rail seat, scaled with k
    ballast_c_over_k = track.ballast.damping_N_s_per_m / track.ballast.stiffness_N_per_m

    # materials: pads from E = k L / A with the as-meshed footprints
    area_bpp = bpp.length_m * bpp.width_m
    E_rp = [pad_modulus_Pa(rp.stiffness_N_per_m, rp.thickness_m, pad_width[r] * rp.length_m) for r in (0, 1)]
    E_bpp = pad_modulus_Pa(bpp.stiffness_N_per_m, bpp.thickness_m, area_bpp)
    E_rp_kLA, E_bpp_kLA = list(E_rp), E_bpp
    if eta is None:
        beta, pad_damping = declared_pad_beta_s(track), PAD_DAMPING_DECLARED
        eta = beta * omega_i
    else:
        beta, pad_damping = rayleigh_beta(eta, omega_i), PAD_DAMPING_ETA
    steel = track.rail_material
    vol_sl = sl.length_m * sl.width_m * sl.height_m
    rho_sl = mass_kg / vol_sl
    mats = [Material(steel.young_Pa, steel.poisson, steel.density_kg_per_m3),
            Material(E_rp[0], fe.pad_poisson, fe.pad_density_kg_per_m3, beta),
            Material(bp.young_Pa, bp.poisson, bp.density_kg_per_m3),
            Material(E_bpp, fe.pad_poisson, fe.pad_density_kg_per_m3, beta)]
    # the MBS sleeper is a rigid mass: stiffening the block tenfold moves its bending
    # modes above the rail-on-pad resonance (plain line: one peak at 475.5 Hz, MBS
    # 482 Hz; with concrete, 421 and 520 Hz) and leaves the static stiffness unchanged
    E_sl = sl.young_Pa * (RIGID_SLEEPER_YOUNG_SCALE if fe.sleeper_model == "rigid" else 1.0)
    mats += [Material(E_sl, sl.poisson, float(rho)) for rho in rho_sl]
    # seat calibration: scale both pad moduli so the assembled FE rail seat (rail foot,
    # railpad, baseplate, baseplate pad on a rigid sleeper) has the MBS rail-seat stiffness
    k_seat = track.rail_seat_stiffness_N_per_m()
    j_c = int(np.argmin(np.abs(xs - centre_x_m)))
    xp_c, xb_c, yb_c = tm.seat_grids[j_c]
    r_c = tm.hotspot_rail
    rail_c = tm.rail_centre_y_m
    seat_args = (tm.section_quads[r_c], xp_c, tm.seat_y_m[r_c] - rail_c[r_c], yb_c[r_c] - rail_c[r_c], xb_c,
                 tm.z_railpad_m, tm.z_baseplate_m, tm.z_baseplate_pad_m)

    def k_of(scale, E0=E_rp[r_c]):
        m4 = [mats[0], dataclasses.replace(mats[1], E_Pa=scale * E0), mats[2],
              dataclasses.replace(mats[3], E_Pa=scale * E_bpp)]
        return seat_stiffness_N_per_m(*seat_args, m4, element_order=tm.element_order)
    if sw is not None:
        # per rail seat of the switch side with a slide chair: the stock railpad and the
        # chair pad each carry their share of k_railpad (the MBS two-beam seat,
        # pipeline.track.switch_panel), E = k_share L / A_own
        a_sw = switch_share(config)
        sw_stock_E = {jj: pad_modulus_Pa((1 - a_sw) * rp.stiffness_N_per_m, rp.thickness_m,
                                         pad_width[sw["rail"]] * rp.length_m) for jj in sw["chair_width_m"]}
        sw_chair_E = {jj: pad_modulus_Pa(a_sw * rp.stiffness_N_per_m, CHAIR_PAD_THICKNESS_M, cw * rp.length_m)
                      for jj, cw in sw["chair_width_m"].items()}
    pad_scale, seat_hist = _pad_scale(k_seat, k_of) if fe.seat_calibration else (1.0, [])
    sw_scales, sw_hist, sw_seat, sw_target = (1.0, 1.0), [], None, None
    if sw is not None and sw_chair_E and fe.seat_calibration:
        # second stage: the stock railpad and the chair pad moduli of the chair seats are
        # scaled so that one such seat on a rigid sleeper has the MBS two-beam seat's
        # flexibility for a load on each rail alone (the baseplate pad keeps the plain
        # calibration; other seats are unchanged)
        sw_seat = j_c if j_c in sw_chair_E else min(sw_chair_E, key=lambda jj: abs(xs[jj] - centre_x_m))
        sub, switch_el = _switch_seat_submesh(mesh, A, sw, sw_seat, tm.seat_grids[sw_seat][0], sw["rail"])
        sw_target = seat_flexibility_m_per_N(config)

        def flex(scales, E_st=sw_stock_E[sw_seat], E_ch=sw_chair_E[sw_seat]):
            m5 = [mats[0], dataclasses.replace(mats[1], E_Pa=scales[0] * pad_scale * E_st), mats[2],
                  dataclasses.replace(mats[3], E_Pa=pad_scale * E_bpp),
                  dataclasses.replace(mats[1], E_Pa=scales[1] * pad_scale * E_ch)]
            return _submesh_seat_flexibility(sub, switch_el, m5, tm.z_baseplate_pad_m[0])
        sw_scales, sw_hist = _chair_seat_scales(sw_target, flex)
    E_rp = [pad_scale * e for e in E_rp]
    E_bpp = pad_scale * E_bpp
    mats[1] = dataclasses.replace(mats[1], E_Pa=E_rp[0])
    mats[3] = dataclasses.replace(mats[3], E_Pa=E_bpp)
    mat_ids = mesh.material_ids.copy()
    if abs(E_rp[1] - E_rp[0]) > 1e-9 * E_rp[0]:
        # rail 1's railpads are narrower or wider (other section mesh): own material id
        mats.append(Material(E_rp[1], fe.pad_poisson, fe.pad_density_kg_per_m3, beta))
        rp1 = np.concatenate([np.concatenate(A.element_sets[f"railpad1_s{j}"]) for j in range(len(xs))])
        mat_ids[rp1] = len(mats) - 1
        mesh = HexMesh(mesh.nodes_m, mesh.elements, mat_ids, mesh.node_sets)
    pad_mat_ids = [_RAILPAD, _BPAD] + ([len(mats) - 1] if len(mats) > _SLEEPER0 + len(xs) else [])
    if sw is not None:
        # own stock railpad and chair pad materials per switch-side seat with a chair
        for jj in sw_chair_E:
            for scale, E0, sets in ((sw_scales[0], sw_stock_E[jj], [f"railpad{sw['rail']}_s{jj}"]),
                                    (sw_scales[1], sw_chair_E[jj], [f"chair_pad_s{jj}"])):
                mats.append(Material(scale * pad_scale * E0, fe.pad_poisson, fe.pad_density_kg_per_m3, beta))
                el = np.concatenate(sum((A.element_sets[k] for k in sets), []))
                mat_ids[el] = len(mats) - 1
                pad_mat_ids.append(len(mats) - 1)
        mesh = HexMesh(mesh.nodes_m, mesh.elements, mat_ids, mesh.node_sets)

    sleepers = tm.sleepers
    railpad = RailpadCalibration(
        stiffness_N_per_m=rp.stiffness_N_per_m, thickness_m=rp.thickness_m, length_m=rp.length_m,
        nominal_width_m=rp.width_m, meshed_width_m=tuple(pad_width),
        meshed_area_m2=tuple(w * rp.length_m for w in pad_width), young_kLA_Pa=tuple(E_rp_kLA),
        young_Pa=tuple(E_rp), poisson=fe.pad_poisson,
        shear_stiffness_N_per_m=tuple(e / (2 * (1 + fe.pad_poisson)) * w * rp.length_m / rp.thickness_m
                                      for e, w in zip(E_rp, pad_width)),
        mbs_lateral_stiffness_N_per_m=rp.lateral_stiffness_N_per_m)
    baseplate_pad = BaseplatePadCalibration(
        stiffness_N_per_m=bpp.stiffness_N_per_m, thickness_m=bpp.thickness_m, area_m2=area_bpp,
        young_kLA_Pa=E_bpp_kLA, young_Pa=E_bpp, poisson=fe.pad_poisson,
        shear_stiffness_N_per_m=E_bpp / (2 * (1 + fe.pad_poisson)) * area_bpp / bpp.thickness_m,
        mbs_lateral_stiffness_N_per_m=bpp.lateral_stiffness_N_per_m)
    seat = SeatCalibration(
        enabled=bool(fe.seat_calibration), pad_modulus_scale=pad_scale,
        target_rail_seat_stiffness_N_per_m=k_seat, iterations=tuple(SeatIteration(**h) for h in seat_hist),
        method="both pad moduli scaled so that one assembled FE rail seat on a rigid "
               "sleeper has the MBS rail-seat stiffness (static sub-model)")
    sleeper_record = SleeperCalibration(
        x_m=tuple(xs.tolist()), mass_kg=tuple(mass_kg.tolist()), density_kg_per_m3=tuple(rho_sl.tolist()),
        ballast_vertical_N_per_m=tuple(kbv.tolist()), ballast_lateral_N_per_m=tuple(kbl.tolist()),
        ballast_c_over_k_s=ballast_c_over_k,
        ballast_dashpot_note="c = (track.ballast.damping_N_s_per_m / stiffness_N_per_m) * k, "
                             "as the MBS track's ballast dashpots (pipeline.track.model), so "
                             "FE and MBS ballast dashpots are equal",
        layout_sleeper_ids=tuple(sleepers.sleeper_id.tolist() if "sleeper_id" in sleepers
                                 else tm.sleeper_index.tolist()))
    switch_record = None
    if sw is not None:
        switch_record = SwitchRailCalibration(
            rail=sw["rail"], stock_shift_m=sw["stock_shift_m"],
            x_range_m=(float(sw["x_m"][0]), float(sw["x_m"][-1])), running_x_min_m=sw["running_x_min_m"],
            min_head_width_m=sw["w_min_m"], section_nodes=int(sw["local_ids"].shape[1]),
            chair_seats=tuple(sorted(int(k) for k in sw["chair_width_m"])),
            chair_seat_railpad_young_kLA_Pa={str(k): e for k, e in sw_stock_E.items()},
            chair_seat_railpad_young_Pa={str(k): sw_scales[0] * pad_scale * e for k, e in sw_stock_E.items()},
            chair_pad_young_kLA_Pa={str(k): e for k, e in sw_chair_E.items()},
            chair_pad_young_Pa={str(k): sw_scales[1] * pad_scale * e for k, e in sw_chair_E.items()},
            chair_seat_calibration=ChairSeatCalibration(
                seat=sw_seat, railpad_modulus_scale=sw_scales[0], chair_pad_modulus_scale=sw_scales[1],
                iterations=tuple(ChairSeatIteration(**h) for h in sw_hist),
                target_flexibility_m_per_N=(None if sw_target is None else
                                            tuple(tuple(float(v) for v in row) for row in sw_target)),
                method="stock railpad and chair pad moduli of the chair seats scaled (after the plain "
                       "seat calibration) so that one such seat on a rigid sleeper has the MBS two-beam "
                       "seat's flexibility (pipeline.track.switch_panel.seat_flexibility_m_per_N) for a "
                       "load on the stock rail alone and on the switch rail alone, each by volume"),
            body=(_CROSSING_BODY if sw.get("kind") == "crossing" else
                  "pipeline.fe.switch_rail: planed 60E1 head, 60E1 web, 20 mm foot on a steel slide chair "
                  "with a shelf over the stock rail's foot flange; toe-side of running_x_min_m (head narrower "
                  "than min_head_width_m) the body continues with the head clamped to min_head_width_m, "
                  "not loaded by the wheel"),
            seats=(_CROSSING_SEATS if sw.get("kind") == "crossing" else
                   "switch rail on a steel slide chair over its own pad on the stock rail's baseplate; "
                   "stock railpad and chair pad carry their shares of the MBS railpad stiffness "
                   "(E = k_share L / A_own, shares of pipeline.track.switch_panel.switch_share)"),
            kind=sw.get("kind", "switch"))
    return TrackMaterials(materials=mats, mesh=mesh, pad_material_ids=tuple(pad_mat_ids), eta=eta, pad_beta_s=beta,
                          reference_full_track_resonance_hz=f_track_hz, reference_rail_on_pad_resonance_hz=f_pad_hz,
                          omega_pad_rad_per_s=omega_i, omega_track_rad_per_s=omega_1,
                          rail_seat_stiffness_N_per_m=track.rail_seat_stiffness_N_per_m(),
                          railpad=railpad, baseplate_pad=baseplate_pad, seat_calibration=seat,
                          sleepers=sleeper_record, sleeper_young_Pa=float(E_sl), switch_rail=switch_record,
                          reference_receptance=ref, pad_damping=pad_damping)


_CROSSING_BODY = ("pipeline.fe.crossing_fe: the crossing nose as the switch-rail section (60E1 head with "
                  "the route's gauge face, cut by a vertical face at the nose width of the crossing slices, "
                  "lowered by the nose drop; 60E1 web, 20 mm foot) from the real point (running_x_min_m, "
                  "a free end) to the region's end, the head clamped to min_head_width_m where the nose "
                  "is narrower; the wing rail (FE rail 'rail', 60E1) straight, moved field-wards by "
                  "stock_shift_m, one flangeway from the nose's field face; nose and wing separate "
                  "bodies tied through the bearers")
_CROSSING_SEATS = ("nose on a steel chair over its own pad on the wing rail's baseplate; wing railpad and "
                   "chair pad carry their shares of the MBS railpad stiffness (E = k_share L / A_own, "
                   "shares of pipeline.track.switch_panel.switch_share by foot width), the seat "
                   "calibrated to pipeline.track.switch_panel.seat_flexibility_m_per_N as the switch "
                   "panel's")


def assemble_track_fe(config, tm: TrackMesh, cal: TrackMaterials) -> TrackFEModel:
    """The track model from the mesh and its calibrated materials: mesh quality checked
    (:data:`QUALITY_LIMITS`), K, M and K_pad assembled, ballast springs and dashpots
    c = η_b k / ω_b divided among each sleeper's bottom (vertical, longitudinal) and
    side (lateral) nodes, the rail ends' viscous boundary, C = β K_pad + C_ballast +
    C_ends; the :class:`Calibration` record."""
    track = config.track
    mesh, mats, sw, inv = cal.mesh, cal.materials, tm.switch, tm.node_map
    quality = mesh_quality(mesh)
    qsum = quality.summary()
    if not _QUALITY_OFF:
        _check_quality(qsum)

    unit = [dataclasses.replace(m, beta_s=1.0 if i in cal.pad_material_ids else 0.0) for i, m in enumerate(mats)]
    K_solid, M, K_pad = assemble(mesh, unit)
    n_dof = mesh.n_dof
    kbv = np.asarray(cal.sleepers.ballast_vertical_N_per_m, dtype=float)
    kbl = np.asarray(cal.sleepers.ballast_lateral_N_per_m, dtype=float)

    # ballast springs and dashpots
    rows = []
    for j in range(len(tm.sleeper_nodes)):
        # the merged mesh's sets: on a 20-node mesh they hold the mid-edge nodes too
        b, s = (np.unique(mesh.node_sets[f"sleeper{j}_{k}"]) for k in ("bottom", "side"))
        # shares by tributary area (a uniform Winkler bed): an equal share per node made
        # the bed stiffest where the sleeper's grid is densest, under the rail seats,
        # whose node count grows with the rail section mesh (6 bays, x = -15 m: the
        # ballast layer's static compliance 9 % lower on the refined mesh)
        a_b = _tributary_areas(mesh, b, 2)
        a_s = _tributary_areas(mesh, s, 0)
        for nodes_j, comp, k_tot, name, a in ((b, 2, kbv[j], "vertical", a_b), (s, 1, kbl[j], "lateral", a_s),
                                              (b, 0, kbl[j], "longitudinal", a_b)):
            rows.append(pd.DataFrame({"sleeper": j, "node": nodes_j, "dof": 3 * nodes_j + comp,
                                      "direction": name, "k_N_per_m": k_tot * a / a.sum()}))
    ballast = pd.concat(rows, ignore_index=True)
    ballast["c_N_s_per_m"] = cal.sleepers.ballast_c_over_k_s * ballast.k_N_per_m
    K_b = spring_matrix(n_dof, ballast.dof.to_numpy(), ballast.k_N_per_m.to_numpy())
    C_b = spring_matrix(n_dof, ballast.dof.to_numpy(), ballast.c_N_s_per_m.to_numpy())
    # the switch rail's toe-side end face: a cut through the blade at the region's end
    # (viscous boundary like the rails') unless the toe itself lies in the region (a free end)
    free_ends = ("switch_rail_end_min",) if sw is not None and sw["toe_in_region"] else ()
    C_end, end_info = _end_dashpots(mesh, track.rail_material, free_ends)
    clips = fastening_clips(mesh, len(tm.sleeper_nodes), tm.sleeper_x_m, tm.rail_centre_y_m,
                            chair_seats=() if sw is None else tuple(int(k) for k in sw["chair_width_m"]),
                            switch_side=None if sw is None else int(sw["rail"]))
    K_clip = two_node_springs(n_dof, clips.dof_rail.to_numpy(), clips.dof_seat.to_numpy(),
                              clips.k_N_per_m.to_numpy())
    K = (K_solid + K_b + K_clip).tocsr()

    element_sets = {k: np.concatenate(v) for k, v in tm.assembler.element_sets.items()}
    x_lo, x_hi = tm.x_range_m
    record = MeshRecord(n_nodes=mesh.n_nodes, n_elements=len(mesh.elements), n_dof=n_dof,
                        section_element_size_m=tuple(tm.section_element_size_m),
                        rail_section_nodes=tuple(len(q.nodes_m) for q in tm.section_quads),
                        n_rail_stations=len(tm.station_x_m), x_range_m=(float(x_lo), float(x_hi)),
                        quality=qsum, quality_limits=QUALITY_LIMITS, element=ELEMENT_ORDERS[tm.element_order])
    fe = config.fe
    calibration = Calibration(
        eta=cal.eta, pad_beta_s=cal.pad_beta_s, pad_zeta_at_omega_pad=cal.pad_beta_s * cal.omega_pad_rad_per_s / 2,
        reference_full_track_resonance_hz=cal.reference_full_track_resonance_hz,
        reference_rail_on_pad_resonance_hz=cal.reference_rail_on_pad_resonance_hz,
        omega_pad_rad_per_s=cal.omega_pad_rad_per_s, omega_track_rad_per_s=cal.omega_track_rad_per_s,
        rail_seat_stiffness_N_per_m=cal.rail_seat_stiffness_N_per_m, railpad=cal.railpad,
        baseplate_pad=cal.baseplate_pad, seat_calibration=cal.seat_calibration,
        series_pads="railpad and baseplate pad as separate blocks, steel baseplate between; "
                    "in series they give the MBS rail-seat spring 1/(1/k_railpad + 1/k_baseplate_pad)",
        sleepers=cal.sleepers, rail_ends=RailEnds(**end_info), mesh=record,
        modes_max_frequency_hz=fe.modes_max_frequency_hz, sleeper_model=fe.sleeper_model,
        sleeper_young_Pa=cal.sleeper_young_Pa, centre_x_m=tm.centre_x_m, hotspot_rail=tm.hotspot_rail,
        route=config.scenario.route, switch_rail=cal.switch_rail, pad_damping=cal.pad_damping)
    switch_info = None
    if sw is not None:
        sw_nodes = inv[tm.switch_offset + sw["local_ids"]]
        switch_info = {"rail": sw["rail"], "station_x_m": sw["x_m"].copy(), "station_nodes": sw_nodes,
                       "section_weights": sw["weights"], "head_width_m": sw["w_m"], "height_below_stock_m": sw["dz_m"],
                       "stock_shift_m": sw["stock_shift_m"], "running_x_min_m": sw["running_x_min_m"]}
        if sw.get("kind") == "crossing":
            switch_info.update(kind="crossing", face_gap_m=sw["face_gap_m"], tnp_x_m=sw["tnp_x_m"],
                               origin_y_m=np.asarray(sw["origin_y_m"], dtype=float),
                               slices_end_s_m=sw["slices_end_s_m"])
    x_st = tm.station_x_m
    return TrackFEModel(mesh=mesh, materials=mats, K=K, M=M.tocsr(), n_dof=n_dof,
                        fixed_dofs=np.zeros(0, dtype=np.int64), element_sets=element_sets,
                        sleeper_x_m=tm.sleeper_x_m, rail_y_m=tm.rail_centre_y_m, centre_x_m=tm.centre_x_m,
                        hotspot_rail=tm.hotspot_rail, calibration=calibration,
                        rail_station_x_m=(x_st.copy(), x_st.copy()), rail_station_nodes=tm.station_nodes,
                        rail_section_weights=tm.section_weights, ballast=ballast,
                        parts=TrackParts(K_pad=K_pad.tocsr(), K_ballast=K_b, C_ballast=C_b, C_ends=C_end,
                                         K_clips=K_clip),
                        reference_tables={"hysteretic": cal.reference_receptance,
                                          "viscous": reference_receptance_table(config, "viscous")},
                        switch_rail=switch_info, clips=clips)


def two_node_springs(n_dof: int, dofs_a, dofs_b, k_N_per_m) -> sp.csr_matrix:
    """Stiffness matrix (N/m, csr (n_dof, n_dof)) of springs k between DOF a and DOF b
    (each spring k [[1, -1], [-1, 1]] on (a, b); repeated pairs add up)."""
    a = np.asarray(dofs_a, dtype=np.int64).reshape(-1)
    b = np.asarray(dofs_b, dtype=np.int64).reshape(-1)
    k = np.broadcast_to(np.asarray(k_N_per_m, dtype=float), a.shape)
    if np.any(k < 0):
        raise ValueError("two_node_springs: stiffness must be >= 0")
    r = np.concatenate([a, b, a, b])
    c = np.concatenate([a, b, b, a])
    v = np.concatenate([k, k, -k, -k])
    return sp.csr_matrix((v, (r, c)), shape=(n_dof, n_dof))


def fastening_clips(mesh: HexMesh, n_sleepers: int, sleeper_x_m, rail_y_m, *, chair_seats=(),
                    switch_side: int | None = None,
                    k_clamp_N_per_m: float = CLIP_STIFFNESS_N_PER_M) -> pd.DataFrame:
    """The fastening clamps of rails 0 and 1: at each rail seat one clamp per rail-foot
    toe (the seat's field and gauge edge), a vertical (z) spring from each rail-foot
    bottom node on that edge to the railpad-bottom (baseplate-top) node under it,
    ``k_clamp_N_per_m`` (N/m, :data:`CLIP_STIFFNESS_N_PER_M`) shared equally by the
    edge's nodes. At the slide-chair seats of the switch side the gauge toe is under
    the chair's shelf: only the field clamp. Columns: sleeper, rail, toe, node_rail,
    node_seat, dof_rail, dof_seat, k_N_per_m.

    The spring acts at the foot-bottom edge node rather than at the toe's contact on
    the foot top, 10-15 mm above it: the foot edge moves as one there (steel, against
    the pad's 10 mm of elastomer). The clamp's preload (toe load) is not a stiffness
    and is not modelled; see :func:`pipeline.faults.structural.loose_fastening_fault`
    for what its loss means in this linear model."""
    X = mesh.nodes_m
    sx = np.asarray(sleeper_x_m, dtype=float)
    half = 0.5 * np.min(np.diff(sx)) if len(sx) > 1 else np.inf
    cz = X[mesh.elements, 2].mean(axis=1)
    rows = []
    for r in (0, 1):
        foot = np.asarray(mesh.node_sets[f"rail{r}_foot_bottom"], dtype=np.int64)
        z_foot = X[foot, 2].min()
        below_el = np.flatnonzero(cz < z_foot - 1e-9)
        seats = np.intersect1d(foot, mesh.elements[below_el].reshape(-1))
        field_sign = 1.0 if float(np.atleast_1d(rail_y_m)[r]) > 0 else -1.0   # the field is away from y = 0
        for j in range(n_sleepers):
            sj = seats[np.abs(X[seats, 0] - sx[j]) < half]
            if sj.size == 0:
                continue
            y = X[sj, 1]
            for toe, y_edge in (("field", y.max() if field_sign > 0 else y.min()),
                                ("gauge", y.min() if field_sign > 0 else y.max())):
                if toe == "gauge" and r == switch_side and j in chair_seats:
                    continue
                edge = sj[np.abs(y - y_edge) < 1e-6]
                # the node under each edge node: the lowest node on its vertical line of
                # the elements below it (the railpad's bottom; on hex20 not its mid-edge node)
                el = below_el[np.isin(mesh.elements[below_el], edge).any(axis=1)]
                cand = np.unique(mesh.elements[el].reshape(-1))
                seat_nodes = []
                for n in edge:
                    line = cand[(np.abs(X[cand, 0] - X[n, 0]) < 1e-7) & (np.abs(X[cand, 1] - X[n, 1]) < 1e-7)
                                & (X[cand, 2] < X[n, 2] - 1e-9)]
                    if line.size == 0:
                        raise ValueError(f"fastening_clips: no railpad node under rail {r}'s seat node {n} "
                                         f"at sleeper {j}")
                    seat_nodes.append(line[np.argmin(X[line, 2])])
                seat_nodes = np.asarray(seat_nodes, dtype=np.int64)
                rows.append(pd.DataFrame({"sleeper": j, "rail": r, "toe": toe, "node_rail": edge,
                                          "node_seat": seat_nodes, "dof_rail": 3 * edge + 2,
                                          "dof_seat": 3 * seat_nodes + 2,
                                          "k_N_per_m": k_clamp_N_per_m / len(edge)}))
    cols = ["sleeper", "rail", "toe", "node_rail", "node_seat", "dof_rail", "dof_seat", "k_N_per_m"]
    return pd.concat(rows, ignore_index=True)[cols] if rows else pd.DataFrame(columns=cols)


def _tributary_areas(mesh: HexMesh, nodes, normal_axis: int) -> np.ndarray:
    """Tributary area (m^2) of each of ``nodes`` on the planar faces they span normal to
    ``normal_axis`` (HRZ-lumped on 20-node faces, so every share is positive)."""
    a = face_load(mesh, nodes, np.eye(3)[normal_axis], normal_axis, lumped=True).reshape(-1, 3)
    a = a[nodes, normal_axis]
    if not np.all(a > 0):
        raise ValueError("ballast: a sleeper face node has no tributary area (face not meshed)")
    return a


def _rail_block(q: QuadMesh, y_m: float, x_m: np.ndarray) -> HexMesh:
    """Rail section q at lateral position y_m extruded through the stations x_m."""
    ns = len(q.nodes_m)
    yz = q.nodes_m + np.array([y_m, 0.0])
    nodes = np.column_stack([np.repeat(x_m, ns), np.tile(yz, (len(x_m), 1))])
    base = (np.arange(len(x_m) - 1) * ns)[:, None, None]
    el = np.concatenate([q.quads[None] + base, q.quads[None] + base + ns], axis=2).reshape(-1, 8)
    return HexMesh(nodes, el, np.full(len(el), _RAIL))


def pad_modulus_Pa(stiffness_N_per_m: float, thickness_m: float, area_m2: float) -> float:
    """Equivalent Young's modulus of a pad block, E = k·L/A (Pa).

    Parameters
    ----------
    stiffness_N_per_m : float
        Compressive stiffness k of the pad, N/m.
    thickness_m : float
        Pad thickness L, m.
    area_m2 : float
        Loaded area A, m².

    Returns
    -------
    float
        E in Pa. Reference: f = k·δ and δ = f·L/(A·E) (Pillai et al. 2022).
    """
    for name, v in (("stiffness_N_per_m", stiffness_N_per_m), ("thickness_m", thickness_m),
                    ("area_m2", area_m2)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v}")
    return float(stiffness_N_per_m * thickness_m / area_m2)


def seat_stiffness_N_per_m(q: QuadMesh, xp, seat_y, yb, xb, z_rp, z_bp, z_bpp, materials,
                           element_order: int = 1) -> float:
    """Static vertical stiffness of one FE rail seat on a rigid sleeper (N/m).

    Sub-model: the rail over the railpad's length (section mesh q), railpad, baseplate
    and baseplate pad as meshed in the track model, the baseplate pad's bottom fixed;
    a uniform vertical load on the rail segment (section-area weighted at every
    station); stiffness = load / section-weighted mean rail displacement. It includes
    the bending of the baseplate over the baseplate pad and of the rail-foot flanges
    over the railpad, which the MBS rail-seat spring lumps into one k. ``element_order``
    as :func:`build_track_fe` (load and mean displacement on the corner nodes).
    """
    A = _Assembler()
    A.add(_rail_block(q, 0.0, xp))
    A.add(grid_block(xp, seat_y, z_rp, _RAILPAD))
    A.add(grid_block(xb, yb, z_bp, _BASEPLATE))
    A.add(grid_block(xb, yb, z_bpp, _BPAD))
    mesh = merge_coincident_nodes(A.mesh(), tol_m=1e-7)
    if element_order == 2:
        mesh = quadratic_mesh(mesh)
    K, _, _ = assemble(mesh, materials[:4])
    z = mesh.nodes_m[:, 2]
    fixed = dofs(np.flatnonzero(np.abs(z - z_bpp[0]) < 1e-9))
    rail = np.flatnonzero(mesh.material_ids == _RAIL)
    rail_nodes = np.unique(mesh.corners[rail])
    w = np.zeros(mesh.n_nodes)
    # weight of each rail corner node: its share of the rail segment's volume (lumped)
    X = mesh.nodes_m[mesh.corners[rail]]
    xi, wg = hex8.gauss_points(2)
    detJ = np.linalg.det(hex8.jacobian(X, hex8.shape_derivatives(xi)))
    vol = detJ @ wg
    np.add.at(w, mesh.corners[rail].ravel(), np.repeat(vol / 8, 8))
    w /= w.sum()
    F = np.zeros(mesh.n_dof)
    F[3 * rail_nodes + 2] = w[rail_nodes]
    u = StaticSolver(K, fixed).solve(F)
    return float(1.0 / (w[rail_nodes] @ u[3 * rail_nodes + 2]))


#: Lateral clearance between a slide chair and the stock rail's foot edge, m.
CHAIR_CLEARANCE_M = 0.005
#: Thickness of the pad between a slide chair and the switch rail's foot, m (a modelling
#: layer for the sliding contact; its modulus is calibrated, see calibrate_track_fe).
CHAIR_PAD_THICKNESS_M = 0.005
#: Bottom of the slide chair's shelf over the stock rail's foot flange, m (that flange's
#: top is below 16 mm where the shelf reaches, see pipeline.fe.switch_rail).
SHELF_BOTTOM_Z_M = 0.022


def switch_side_rail(layout, route: str) -> int | None:
    """FE rail index (0 left, +y; 1 right) of the closed switch rail on ``route``.

    The rule of :func:`pipeline.mbs.wheel_rail.build_contact_tables`: the diverging
    route's switch rail is on the outer side of the turn, the through route's on the
    other; a right-hand turnout turns right. None for another route name."""
    if route not in ("through", "diverging"):
        return None
    return closed_switch_rail_index(layout, route)


def _switch_plan(config, layout, centre_x_m, x_st, h_sec, section):
    """Switch-rail block and its data, or None outside the switch panel.

    In the panel (the layout's switch slices, toe to heel, contain the centre) the
    switch rail's running surface is the rail stations where its head is at least
    :func:`pipeline.track.switch_rail_section.min_head_width_m` (w_min) wide, from
    ``running_x_min_m`` on; toe-side of it, down to the FE region's first station or the
    toe, whichever is nearer the heel, the blade's body is meshed too (the "stub"), with
    the head clamped to w_min and lowered as the layout gives it, so that the switch rail
    carries bending moment across the running start as the real blade does instead of
    ending in a free cut there. The real head there is narrower than w_min; web and
    foot carry most of the bending, so the stub errs slightly stiff (on this body, with
    the head lowered 10.4 mm as 1.3 m from the toe, I_yy is 911 cm⁴ at w_min against
    849 cm⁴ with the head's field flange planed off entirely, +7 %; the real switch
    sections are stiffer than this body, :mod:`pipeline.fe.switch_rail`). The wheel does
    not run on the stub (:func:`pipeline.fe.structure.contact_weights`).
    Geometry per station x (f towards the field of the switch side; w(x) the meshed head
    width): stock rail centre at f = w_c (the layout's head width at the centre,
    straight), the planed face at f = w_c + f_g (straight, against the stock rail's
    gauge face), the switch-rail centre line at f = w_c - w(x) (on the running range its
    gauge face follows the route's gauge line; on the stub, whose clamped head is wider
    than the real one, it lies w_min - w_layout(x) gauge-side of it); at the centre
    this is exactly
    :func:`pipeline.contact.profiles.switch_station_parts`.
    """
    r = switch_side_rail(layout, config.scenario.route)
    sl = getattr(layout, "switch_slices", None)
    if r is None or sl is None or len(sl) < 2:
        return None
    xs_sl = sl.x_m.to_numpy(float)
    if not (xs_sl[0] < centre_x_m < xs_sl[-1]):
        return None
    geo = srs.switch_geometry(section)
    w_min = srs.min_head_width_m(geo)
    w_max = -geo.f_hb_m - geo.f_gauge_m
    w_layout = lambda x: np.minimum(np.interp(x, xs_sl, sl.head_width_m.to_numpy(float)), w_max)
    # the meshed head width: the stub's head clamped to w_min (the section mesh's limit);
    # the chair limit uses this one too, as the stock rail lies w(x) field-side of the
    # switch section's origin
    w_of = lambda x: np.maximum(w_layout(x), w_min)
    dz_of = lambda x: np.interp(x, xs_sl, sl.height_below_stock_m.to_numpy(float))
    inside = (x_st >= xs_sl[0] - 1e-9) & (x_st <= xs_sl[-1] + 1e-9)
    running = inside & (w_layout(x_st) >= w_min)
    if np.count_nonzero(running) < 2 or np.any(np.diff(np.flatnonzero(running)) != 1):
        return None
    i_run = np.flatnonzero(running)
    x_run = float(x_st[i_run[0]])
    # the blade body toe-side of the running range: the region's stations there (inside
    # the slices) are meshed too, unloaded, with the head clamped to w_min
    keep = (inside & (x_st <= x_st[i_run[-1]] + 1e-9)) if _SWITCH_STUB else running
    x = x_st[keep]
    w, dz = w_of(x), dz_of(x)
    stub = x < x_run - 1e-9
    # near the toe the blade is lowered most (14 mm at the toe by default): on the stub
    # clamp it into the section mesh's range (a running station outside it still raises)
    dz[stub] = np.clip(dz[stub], 0.0, 0.5 * srs.HEAD_DEPTH_M - 1e-4)
    w_c = float(w_layout(centre_x_m))
    half_foot = float(np.max(np.abs(section.outline_m[:, 0])))
    plan = planed_rail_block(r, x, w, dz, w_c, config.track.gauge_m, h_sec[r], geo, section)
    plan.update({"stock_shift_m": w_c, "w_min_m": float(w_min), "running_x_min_m": x_run,
                 "toe_in_region": bool(_SWITCH_STUB and xs_sl[0] > x_st[0] + 1e-9),
                 # slide chairs: at the seats whose pad stations all carry the switch rail,
                 # under the switch-rail foot nodes gauge-side of the stock rail's foot edge
                 "chair_limit": lambda x0: float(w_of(x0)) - half_foot - CHAIR_CLEARANCE_M,
                 "shelf_f_max_m": geo.tw_m, "chair_width_m": {}})
    return plan


def planed_rail_block(r: int, x, w, dz, w_c, gauge_m: float, h_m: float, geo, section) -> dict:
    """The block of a planed rail beside the rail of FE side ``r`` (the switch rail, or
    the crossing nose, :mod:`pipeline.fe.crossing_fe`) and its section data.

    Stations ``x`` (m), head width ``w`` and lowering ``dz`` per station (m,
    :func:`pipeline.fe.switch_rail.switch_rail_section_quads`, one topology for all,
    the widest station's counts); the section origin (the unplaned head's centre line)
    at f = w_c - w(x) field-side of the side's nominal rail centre line (m; w_c a float or one value
    per station), so that at
    w = w_c its gauge face lies on the route's gauge line. Returns a dict with the side
    ("rail", "sign"), the stations ("x_m", "w_m", "dz_m"), the hexahedral "block"
    (material rail), "local_ids" (n_st, n_section_nodes), named section "points",
    "weights" (section area shares) and the foot-bottom nodes ("foot_nodes", their f
    "foot_f_m", sorted)."""
    x, w, dz = (np.asarray(a, dtype=float) for a in (x, w, dz))
    w_c = np.asarray(w_c, dtype=float)
    sign = 1.0 if r == 0 else -1.0  # towards the field of rail r
    y_nom = sign * (gauge_m / 2 + section.head_width_m / 2)
    i_ref = int(np.argmax(w))
    counts = swr.switch_section_counts(h_m, w[i_ref], dz[i_ref], geo)
    merge = swr.switch_merge_map(w[i_ref], dz[i_ref], counts, geo)
    secs = [swr.switch_rail_section_quads(wi, di, counts, geo, _RAIL, merge) for wi, di in zip(w, dz)]
    ns = len(secs[0].nodes_m)
    f = np.stack([q.nodes_m[:, 0] for q in secs])  # (n_st, ns)
    z = np.stack([q.nodes_m[:, 1] for q in secs])
    y = y_nom + sign * ((w_c - w)[:, None] + f)
    nodes = np.column_stack([np.repeat(x, ns), y.ravel(), z.ravel()])
    quads = secs[0].quads if sign > 0 else secs[0].quads[:, ::-1]  # mirrored: keep CCW
    base = (np.arange(len(x) - 1) * ns)[:, None, None]
    el = np.concatenate([quads[None] + base, quads[None] + base + ns], axis=2).reshape(-1, 8)
    block = HexMesh(nodes, el, np.full(len(el), _RAIL))
    # named section points (the same section node at every station: fixed topology)
    q0 = secs[i_ref]
    fy, fz = q0.nodes_m.T
    b = _boundary_nodes(q0)
    top_z = geo.height_m - dz[i_ref]
    top = b[np.argmin(np.abs(fy[b]) + 10.0 * np.abs(fz[b] - top_z))]
    zg = top_z - 0.014
    gauge = b[(fy[b] < -geo.tw_m) & (fz[b] > geo.z_hb_m - dz[i_ref] + 1e-6)]
    field = b[(fy[b] > geo.tw_m) & (fz[b] > geo.z_hb_m - dz[i_ref] + 1e-6)]
    A0, _, zc, _, _ = _quad_section_props(q0)
    web = b[(np.abs(np.abs(fy[b]) - geo.tw_m) < 1e-9) & (fz[b] > srs.FOOT_BOTTOM_Z_M + srs.FOOT_THICKNESS_M + 1e-6)
            & (fz[b] < geo.z_hb_m - dz[i_ref] - 1e-6)]
    web_l = web[fy[web] < 0][np.argmin(np.abs(fz[web[fy[web] < 0]] - zc))]
    web_r = web[fy[web] > 0][np.argmin(np.abs(fz[web[fy[web] > 0]] - zc))]
    points = {"running_top": np.array([top]),
              "foot_bottom": np.flatnonzero(np.abs(fz - srs.FOOT_BOTTOM_Z_M) < 1e-9),
              "web_neutral_axis": np.array([web_l, web_r]),
              "head_side_gauge": np.array([gauge[np.argmin(np.abs(fz[gauge] - zg))]]),
              "head_side_field": np.array([field[np.argmin(np.abs(fz[field] - zg) + 10 * np.abs(fy[field] - fy[field].max()))]])}
    fb = points["foot_bottom"]
    fb = fb[np.argsort(fy[fb])]
    return {"rail": int(r), "sign": sign, "x_m": x, "w_m": w, "dz_m": dz, "block": block,
            "local_ids": np.arange(len(x))[:, None] * ns + np.arange(ns)[None, :],
            "points": points, "weights": _section_area_weights(q0), "foot_f_m": fy[fb], "foot_nodes": fb}


def _quad_section_props(q: QuadMesh):
    """Area, centroid (y, z) and second moments of a quad section mesh (exact for
    straight-sided quads: each quad is its 4-node polygon), m units."""
    props = np.array([polygon_second_moments(q.nodes_m[k]) for k in q.quads])
    a, yc, zc, iyy, izz = props.T
    A = a.sum()
    Y, Z = (a @ yc) / A, (a @ zc) / A
    return float(A), float(Y), float(Z), float(np.sum(iyy + a * (zc - Z) ** 2)), float(np.sum(izz + a * (yc - Y) ** 2))


def _add_chair(A, sw, j, x0, xp, z_rp, sw_off):
    """Slide chair (steel, material of the baseplate) on the baseplate and the pad between
    it and the switch rail at seat j; returns the lateral node positions (global y,
    sorted) of the chair's foot on the baseplate, or None.

    The pad (``CHAIR_PAD_THICKNESS_M``) lies between the chair's top and the switch
    rail's foot, where the real switch rail slides on the chair: the switch rail is not
    bonded to the steel block, so the block does not stiffen its bending over the chair
    (with the chair bonded to the rail foot and the pad under the chair, the FE switch
    rail was 10-35 % stiffer under a static load than the MBS two-beam track's beam,
    scripts/switch_panel_mbs_vs_fe.py)."""
    x = sw["x_m"]
    if xp[0] < x[0] - 1e-9 or xp[-1] > x[-1] + 1e-9:
        return None
    f_lim = sw["chair_limit"](x0)
    low = sw["foot_f_m"] <= f_lim + 1e-9
    shelf = ~low & (sw["foot_f_m"] <= sw["shelf_f_max_m"] + 1e-9)
    if np.count_nonzero(low) < 2:
        return None
    ist = np.array([int(np.argmin(np.abs(x - xi))) for xi in xp])
    i0 = int(np.argmin(np.abs(xp - x0)))
    z_top = srs.FOOT_BOTTOM_Z_M - CHAIR_PAD_THICKNESS_M
    # lower part (baseplate top .. the pad) gauge-side of the stock rail's foot edge; the
    # shelf (SHELF_BOTTOM_Z_M .. the pad) reaches over the stock foot flange to under the
    # switch-rail web, so the switch rail is not carried eccentrically
    parts = [(np.flatnonzero(low), [z_rp[0], 0.0, SHELF_BOTTOM_Z_M, z_top])]
    if np.any(shelf):
        edge = np.flatnonzero(low)[np.argmax(sw["foot_f_m"][low])]
        parts.append((np.concatenate([[edge], np.flatnonzero(shelf)]), [SHELF_BOTTOM_Z_M, z_top]))
    y_foot, y_lo, y_hi = None, np.inf, -np.inf
    for k, (idx, zz) in enumerate(parts):
        sel = sw["foot_nodes"][idx]
        Y = sw["block"].nodes_m[sw["local_ids"][ist][:, sel], 1]  # (n_xp, n_sel) switch foot nodes
        Y = Y[:, np.argsort(Y[i0])]
        y_fix = Y[i0]
        nx, ny = len(xp), len(y_fix)
        for zs, mat, sets in ((zz, _BASEPLATE, ["slide_chair", f"slide_chair_s{j}"]),
                              ([z_top, srs.FOOT_BOTTOM_Z_M], _RAILPAD, ["railpad", f"chair_pad_s{j}"])):
            blk = grid_block(xp, y_fix, zs, mat)
            nodes = blk.nodes_m.copy()
            # the chair's top and the whole pad on the switch rail's (slightly
            # x-dependent) foot nodes: conforming, and the pad's sides vertical
            layers = [len(zs) - 1] if mat == _BASEPLATE else [0, 1]
            for layer in layers:
                nodes[(layer * ny + np.arange(ny)[None, :]) * nx + np.arange(nx)[:, None], 1] = Y
            A.add(HexMesh(nodes, blk.elements, blk.material_ids), sets)
        y_lo, y_hi = min(y_lo, y_fix[0]), max(y_hi, y_fix[-1])
        if k == 0:
            y_foot = y_fix
    sw["chair_width_m"][j] = float(y_hi - y_lo)
    return y_foot


def _switch_seat_submesh(mesh: HexMesh, A, sw, j, xp, r):
    """Seat j of the switch side cut out of the assembled mesh: stock rail and switch
    rail over the pad length, railpad, slide chair, chair pad, baseplate, baseplate pad;
    local material ids 0 steel rail, 1 stock railpad, 2 baseplate/chair steel, 3 baseplate
    pad, 4 chair pad. Returns the sub-mesh and a flag per element: the switch rail's."""
    es = {k: np.concatenate(v) for k, v in A.element_sets.items()}
    X = mesh.nodes_m[mesh.elements, 0]
    over = np.all((X >= xp[0] - 1e-9) & (X <= xp[-1] + 1e-9), axis=1)
    stock_el, switch_el = (e[over[e]] for e in (es[f"rail{r}"], es["switch_rail"]))
    parts = [(stock_el, 0), (switch_el, 0), (es[f"railpad{r}_s{j}"], 1), (es[f"chair_pad_s{j}"], 4),
             (es[f"slide_chair_s{j}"], 2), (es[f"baseplate{r}_s{j}"], 2), (es[f"baseplate_pad{r}_s{j}"], 3)]
    el = np.concatenate([p for p, _ in parts])
    mid = np.concatenate([np.full(len(p), m) for p, m in parts])
    is_switch = np.zeros(len(el), bool)
    is_switch[len(stock_el):len(stock_el) + len(switch_el)] = True
    nodes = np.unique(mesh.elements[el])
    new = np.full(mesh.n_nodes, -1)
    new[nodes] = np.arange(len(nodes))
    return HexMesh(mesh.nodes_m[nodes], new[mesh.elements[el]], mid), is_switch


def _submesh_seat_flexibility(sub: HexMesh, switch_el, materials, z_fix_m: float) -> np.ndarray:
    """Flexibility (2 x 2, m/N) of a chair-seat sub-mesh on a rigid sleeper for vertical
    loads on (stock rail, switch rail): bottom nodes at z_fix_m fixed, 1 N on each
    rail's elements distributed by volume, the response the volume-weighted mean
    vertical displacement of each rail (the definition of :func:`seat_stiffness_N_per_m`,
    per rail)."""
    K, _, _ = assemble(sub, materials[:5])
    fixed = dofs(np.flatnonzero(np.abs(sub.nodes_m[:, 2] - z_fix_m) < 1e-9))
    xi, wg = hex8.gauss_points(2)
    W = np.zeros((sub.n_nodes, 2))
    for col, sel in enumerate((~switch_el & (sub.material_ids == 0), switch_el)):
        el = np.flatnonzero(sel)
        vol = np.linalg.det(hex8.jacobian(sub.nodes_m[sub.corners[el]], hex8.shape_derivatives(xi))) @ wg
        np.add.at(W[:, col], sub.corners[el].ravel(), np.repeat(vol / 8, 8))
        W[:, col] /= W[:, col].sum()
    F = np.zeros((sub.n_dof, 2))
    F[2::3] = W
    U = StaticSolver(K, fixed).solve(F)
    return W.T @ U[2::3]


def _chair_seat_scales(target, flex_of_scales, n_iter: int = 12, rtol: float = 1e-6) -> tuple[tuple, list]:
    """Scales (stock railpad, chair pad) with diag(flex_of_scales(s)) = diag(target):
    Newton on the logarithms, forward-difference Jacobian (each flexibility falls with
    its own pad's scale)."""
    goal = np.log(np.diag(target))
    u = np.zeros(2)
    hist = []

    def evaluate(u_):
        F = flex_of_scales(np.exp(u_))
        hist.append(dict(scales=tuple(float(v) for v in np.exp(u_)), flexibility_stock_m_per_N=float(F[0, 0]),
                         flexibility_switch_m_per_N=float(F[1, 1]), flexibility_coupling_m_per_N=float(F[0, 1])))
        return np.log(np.diag(F))
    r = evaluate(u) - goal
    for _ in range(n_iter):
        if np.max(np.abs(r)) < rtol:
            break
        h = 1e-3
        J = np.column_stack([(evaluate(u + h * e) - goal - r) / h for e in np.eye(2)])
        u = u - np.linalg.solve(J, r)
        if not np.all(np.isfinite(u)) or np.any(np.abs(u) > 12):
            raise ValueError("chair-seat calibration: the FE slide-chair seat cannot reach the MBS two-beam "
                             "seat's flexibility (steel parts too flexible); set fe.seat_calibration = false")
        r = evaluate(u) - goal
    else:
        if np.max(np.abs(r)) >= rtol:
            raise ValueError(f"chair-seat calibration did not converge (log residual {np.max(np.abs(r)):.2e})")
    return tuple(float(v) for v in np.exp(u)), hist


def _pad_scale(k_target: float, k_of_scale, n_iter: int = 6, rtol: float = 1e-6) -> tuple[float, list]:
    """Scale s of the pad moduli with k_of_scale(s) = k_target (secant on 1/k against 1/s)."""
    s_hist, k_hist = [1.0], [k_of_scale(1.0)]
    s = k_target / k_hist[0]
    for _ in range(n_iter):
        k = k_of_scale(s)
        s_hist.append(s)
        k_hist.append(k)
        if abs(k / k_target - 1) < rtol:
            break
        a0, a1 = 1 / s_hist[-2], 1 / s_hist[-1]
        b0, b1 = 1 / k_hist[-2], 1 / k_hist[-1]
        slope = (b1 - b0) / (a1 - a0) if a1 != a0 else 1.0 / k_target
        s = 1.0 / (a1 + (1 / k_target - b1) / slope)
        if not (np.isfinite(s) and s > 0):
            raise ValueError(f"seat calibration: the FE rail seat cannot reach k = {k_target:.4g} N/m "
                             f"(steel parts too flexible); set fe.seat_calibration = false")
    return s, [dict(scale=float(a), k_N_per_m=float(b)) for a, b in zip(s_hist, k_hist)]


def _merge_map(raw: HexMesh, merged: HexMesh) -> np.ndarray:
    """Old -> new node numbers of merge_coincident_nodes (recovered from coordinates)."""
    _, idx = cKDTree(merged.nodes_m).query(raw.nodes_m)
    return idx


def _sort_running_top(mesh: HexMesh, station_nodes) -> HexMesh:
    sets = dict(mesh.node_sets)
    for k, v in mesh.node_sets.items():
        if k.endswith("_running_top"):
            sets[k] = v[np.argsort(mesh.nodes_m[v, 0], kind="stable")]
    return HexMesh(mesh.nodes_m, mesh.elements, mesh.material_ids, sets)


def _check_quality(q: dict) -> None:
    lim = QUALITY_LIMITS
    if not (q["min_detJ_gauss"] > lim["min_detJ_gauss"] and q["min_scaled_jacobian"] >= lim["min_scaled_jacobian"]
            and q["max_aspect_ratio"] <= lim["max_aspect_ratio"]):
        raise ValueError(f"mesh quality outside limits {lim}: {q}; refine fe.length_element_max_m "
                         f"or fe.section_element_size_m")


def _end_dashpots(mesh: HexMesh, steel, free_ends=()):
    """Lysmer-Kuhlemeyer viscous boundary on the rail end faces (node sets
    ``rail{r}_end_min/max``, ``switch_rail_end_min/max``), except the sets named in
    ``free_ends`` (real free ends inside the region: the switch rail's toe)."""
    E, nu, rho = steel.young_Pa, steel.poisson, steel.density_kg_per_m3
    G = E / (2 * (1 + nu))
    cp = np.sqrt(E * (1 - nu) / ((1 + nu) * (1 - 2 * nu)) / rho)
    cs = np.sqrt(G / rho)
    C = sp.csr_matrix((mesh.n_dof, mesh.n_dof))
    area_total = 0.0
    for name, ids in mesh.node_sets.items():
        if not (name.startswith(("rail", "switch_rail")) and ("_end_min" in name or "_end_max" in name)) \
                or name in free_ends:
            continue
        a = face_load(mesh, ids, (1.0, 0.0, 0.0), 0, lumped=True).reshape(-1, 3)[ids, 0]
        area_total += a.sum()
        C = C + spring_matrix(mesh.n_dof, dofs(ids, (0,)), rho * cp * a)
        C = C + spring_matrix(mesh.n_dof, dofs(ids, (1,)), rho * cs * a)
        C = C + spring_matrix(mesh.n_dof, dofs(ids, (2,)), rho * cs * a)
    info = {"treatment": "Lysmer-Kuhlemeyer viscous boundary on the rail end faces",
            "c_p_m_per_s": float(cp), "c_s_m_per_s": float(cs),
            "end_face_area_total_m2": float(area_total)}
    return C.tocsr(), info
