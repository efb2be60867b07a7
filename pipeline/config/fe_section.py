"""Config section `[fe]`: the calibrated 3-D FE model around the damage hotspot."""

from __future__ import annotations

from dataclasses import dataclass

from pipeline.config.fields import ConfigError, field

__all__ = ["FEConfig"]


def _eta_grid() -> tuple[float, ...]:
    return (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


@dataclass(frozen=True)
class FEConfig:
    """FE region, mesh, calibration and analysis settings.

    Default mesh (8-node hexahedra; 31 980 DOFs on plain line, 46 338 at the default
    hotspot): chosen for speed. Against a mesh with every size divided by 1.6 (plain line,
    6 bays) its vertical receptance differs by <= 0.6 % at 10-500 Hz and 8.8 % at 1 kHz;
    the lateral one is not converged above ~100 Hz (scripts/fe_mesh_convergence.py,
    tests/fe/test_receptance_fe.py::test_receptance_mesh_convergence).
    """

    centre: float | str = field("hotspot", unit="m", ge=-1000.0, le=1000.0, choices=("hotspot", "crossing"),
                                doc="centre of the FE region: 'hotspot' (the top MBS damage hotspot), "
                                    "'crossing' (the theoretical nose point, on the crossing side's rail: "
                                    "nose and wing rail meshed, fe.crossing_nose) or an x along the layout "
                                    "in m; 'crossing' and an x pin the region (the FE model then reads "
                                    "nothing of the MBS passage)")
    n_bays: int = field(12, ge=4, le=60, doc="sleeper bays in the FE region (at least 12)")
    section_element_size_m: float = field(0.025, unit="m", gt=0.001, le=0.05,
                                          doc="element size in the rail cross-section")
    length_element_min_m: float = field(0.075, unit="m", gt=0.002, le=0.5,
                                        doc="element length along the rail at the hotspot")
    length_element_max_m: float = field(0.20, unit="m", gt=0.005, le=1.0,
                                        doc="element length along the rail far from the hotspot")
    eta: float | None = field(None, gt=0.0, le=2.0,
                              doc="pad loss factor for β = η/ω (overrides fe.pad_damping); default: "
                                  "fe.pad_damping decides")
    pad_damping: str = field("declared", choices=("declared", "eta_study"),
                             doc="pad damping of the FE model when fe.eta is not set: 'declared' "
                                 "(β = c/k of the declared rail-seat dashpot, the MBS track's own "
                                 "time constant: one damping model for both) or 'eta_study' (η "
                                 "chosen by the receptance sensitivity study against the MBS track)")
    eta_candidates: list[float] = field(default_factory=_eta_grid, gt=0.0, le=2.0,
                                        doc="η values of the receptance sensitivity study")
    modes_max_frequency_hz: float = field(3000.0, unit="Hz", gt=100.0, le=20000.0,
                                          doc="modal basis cut-off frequency")
    passage_run_in_m: float = field(0.2, unit="m", ge=0.0, le=5.0,
                                    doc="start of the FE wheel passage left out of the FE-vs-MBS "
                                        "error metrics: the FE starts from static equilibrium while "
                                        "the MBS wheel may be moving)")
    passage_time_step_s: float = field(1e-4, unit="s", gt=1e-6, le=1e-2,
                                       doc="time step of the wheel passage")
    far_rail_section_element_size_m: float = field(
        0.04, unit="m", gt=0.001, le=0.05,
        doc="element size in the cross-section of the rail the hotspot is not on")
    substructure_element_size_m: float = field(
        0.15, unit="m", gt=0.005, le=0.5,
        doc="largest element size of baseplates and sleepers away from the rail seats")
    sleeper_layers: int = field(1, ge=1, le=8, doc="elements through the sleeper depth")
    sleeper_model: str = field("rigid", choices=("rigid", "concrete"),
                               doc="FE sleeper blocks: 'rigid' (Young's modulus x10, mass unchanged) "
                                   "behaves as the MBS track's rigid sleeper masses; 'concrete' uses "
                                   "track.sleeper.young_Pa, whose bending modes split the rail-on-pad "
                                   "resonance (plain line: 421 and 520 Hz against the MBS's 482 Hz)")
    length_growth: float = field(1.25, ge=1.0, le=2.0,
                                 doc="ratio of neighbouring element lengths along the rail")
    pad_poisson: float = field(0.0, ge=0.0, lt=0.5,
                               doc="Poisson's ratio of railpad and baseplate pad (0 makes the "
                                   "block stiffness exactly E·A/L)")
    pad_density_kg_per_m3: float = field(1200.0, unit="kg/m^3", gt=0.0, le=3000.0,
                                         doc="density of railpad and baseplate pad")
    seat_calibration: bool = field(True, doc="scale the pad moduli E = k·L/A by one factor so that the "
                                             "assembled FE rail seat (baseplate bending included) has "
                                             "the MBS rail-seat stiffness")
    switch_rail: bool = field(True, doc="in the switch panel, mesh the planed switch rail (on slide chairs) "
                                        "beside the stock rail of its side (pipeline.fe.switch_rail)")
    crossing_nose: bool = field(True, doc="with the region's centre in the crossing panel, mesh the crossing "
                                          "nose (its section from the crossing slices, on chairs) beside the "
                                          "wing rail of the crossing side (pipeline.fe.crossing_fe)")
    subsurface_submodel: bool = field(True, doc="compute the subsurface stress of the MBS contact patch with "
                                                "the local FE submodel of the rail head (pipeline.fe.contact_submodel, "
                                                "about 10 s) beside the half-space solution; false: the half-space only")
    misfit_f_min_hz: float = field(10.0, unit="Hz", gt=0.0, le=1000.0,
                                   doc="lower end of the receptance misfit band")
    misfit_f_max_hz: float = field(3000.0, unit="Hz", gt=10.0, le=20000.0,
                                   doc="upper end of the receptance misfit band")

    def check(self, prefix: str) -> None:
        if not self.eta_candidates:
            raise ConfigError(f"{prefix}.eta_candidates",
                              "must list at least one loss factor for the sensitivity study")
        if self.length_element_min_m > self.length_element_max_m:
            raise ConfigError(f"{prefix}.length_element_min_m",
                              f"must be <= length_element_max_m ({self.length_element_max_m:g}), "
                              f"got {self.length_element_min_m:g}")
        if self.misfit_f_min_hz >= self.misfit_f_max_hz:
            raise ConfigError(f"{prefix}.misfit_f_min_hz",
                              f"must be < misfit_f_max_hz ({self.misfit_f_max_hz:g}), "
                              f"got {self.misfit_f_min_hz:g}")
