"""pipeline.fe: finite-element core for the calibrated track model.

Element (:mod:`pipeline.fe.hex8`)
    8-node hexahedron, incompatible modes with Taylor's correction or plain full
    integration; consistent mass.
Mesh (:mod:`pipeline.fe.mesh`, :mod:`pipeline.fe.section_mesh`)
    HexMesh, QuadMesh, mapped_block, merge_quad_meshes, extrude, graded_spacing,
    box_mesh, merge_coincident_nodes, mesh_quality; rectangle and I-section meshes,
    and rail sections from an outline polygon.
Assembly (:mod:`pipeline.fe.assembly`)
    Material, assemble (K, M, C = beta K per material), rayleigh_beta,
    spring_matrix, face_load.
Solvers (:mod:`pipeline.fe.solve`)
    factorize, StaticSolver, modal, modal_damping_ratios, frf_direct, frf_modal,
    newmark, modal_time_history.
Post-processing (:mod:`pipeline.fe.strain`)
    locate, strain_at, stress_at, voigt_to_tensor.
Track model (:mod:`pipeline.fe.track_model`, :mod:`pipeline.fe.reference`,
:mod:`pipeline.fe.calibration`)
    TrackFEModel, Calibration, build_track_fe (mesh_track_fe, calibrate_track_fe,
    assemble_track_fe); the MBS reference receptances it is calibrated to; the η
    study, calibrated_track_fe.
Structure and wheel passage (:mod:`pipeline.fe.structure`, :mod:`pipeline.fe.wheel_input`,
:mod:`pipeline.fe.passage`)
    LinearStructure, structure_of, RailPart, rail_part, contact_weights; WheelParams,
    WheelInput, wheel_input_from_mbs; FEPassage, simulate_fe_passage,
    superposed_modal_passages.
Responses (:mod:`pipeline.fe.response`)
    response_points, point_responses, subsurface_under_wheel.
Re-analysis of a structural change (:mod:`pipeline.fe.reanalysis`; the faults that make
the changes are :mod:`pipeline.faults.structural`)
    StiffnessChange, full_reanalysis (and reanalysis.reanalysis: the function is not
    re-exported, its name is the module's).
Response provider of the sensors stage (:mod:`pipeline.fe.provider`, not imported here:
it takes the sensors' provider interface)
    FEResponseProvider, FEWheel, fe_setup.
Stages (:mod:`pipeline.fe.model_stage`, :mod:`pipeline.fe.passage_stage`; the MBS
passage in the FE frame: :mod:`pipeline.fe.mbs_input`)
    FEModelResult, fe_model_stage, FE_MODEL_STAGE; FEPassageResult, FEStageResult,
    fe_stage_result, fe_passage_stage, FE_PASSAGE_STAGE. Imported with the package:
    they import :mod:`pipeline.runner.stage`, and the runner imports no stage module at
    import time (its registry loads them on demand), so there is no cycle.
"""

from pipeline.fe.assembly import (Material, assemble, element_dofs, element_matrices,
                                  face_load, rayleigh_beta, spring_matrix)
from pipeline.fe.mesh import (HexMesh, MeshQuality, QuadMesh, box_mesh, dofs, extrude,
                              graded_spacing, mapped_block, merge_coincident_nodes,
                              merge_quad_meshes, mesh_quality, rectangle_quads)
from pipeline.fe.section_mesh import i_section_quads, rail_section_quads
from pipeline.fe.solve import (Factor, ModalBasis, StaticSolver, TimeHistory, factorize,
                               frf_direct, frf_modal, free_dofs, modal, modal_damping_ratios,
                               modal_time_history, newmark)
from pipeline.fe.strain import locate, strain_at, stress_at, voigt_to_tensor
from pipeline.fe.structure import (SWITCH_RAIL, LinearStructure, RailPart, contact_weights, rail_part,
                                   rail_parts, structure_of)
from pipeline.fe.wheel_input import WheelInput, WheelParams, wheel_input_from_mbs
from pipeline.fe.passage import FEPassage, PassageJob, simulate_fe_passage, superposed_modal_passages
from pipeline.fe.response import point_responses, response_points, subsurface_under_wheel
# not the function reanalysis: it would shadow the module pipeline.fe.reanalysis here
from pipeline.fe.reanalysis import StiffnessChange, full_reanalysis
from pipeline.fe.reference import (local_reference_receptance, reference_receptance_table,
                                   track_resonances_hz)
from pipeline.fe.track_model import (Calibration, DampingChange, TrackFEModel, assemble_track_fe,
                                     build_track_fe, calibrate_track_fe, mesh_track_fe, pad_modulus_Pa)
from pipeline.fe.calibration import calibrated_track_fe, eta_study
from pipeline.fe.model_stage import FE_MODEL_STAGE, FEModelResult, fe_model_stage
from pipeline.fe.passage_stage import (FE_PASSAGE_STAGE, FEPassageResult, FEStageResult,
                                       fe_passage_stage, fe_stage_result)

__all__ = [
    "Factor", "HexMesh", "Material", "MeshQuality", "ModalBasis", "QuadMesh", "StaticSolver",
    "TimeHistory", "assemble", "box_mesh", "dofs", "element_dofs", "element_matrices",
    "extrude", "face_load", "factorize", "free_dofs", "frf_direct", "frf_modal",
    "graded_spacing", "i_section_quads", "locate", "mapped_block", "merge_coincident_nodes",
    "merge_quad_meshes", "mesh_quality", "modal", "modal_damping_ratios",
    "modal_time_history", "newmark", "rail_section_quads", "rayleigh_beta",
    "rectangle_quads", "spring_matrix", "strain_at", "stress_at", "voigt_to_tensor",
    "SWITCH_RAIL", "LinearStructure", "RailPart", "contact_weights", "rail_part", "rail_parts",
    "structure_of", "WheelInput", "WheelParams", "wheel_input_from_mbs",
    "FEPassage", "PassageJob", "simulate_fe_passage", "superposed_modal_passages",
    "point_responses", "response_points", "subsurface_under_wheel",
    "StiffnessChange", "full_reanalysis",
    "local_reference_receptance", "reference_receptance_table", "track_resonances_hz",
    "Calibration", "DampingChange", "TrackFEModel", "assemble_track_fe", "build_track_fe",
    "calibrate_track_fe", "mesh_track_fe", "pad_modulus_Pa", "calibrated_track_fe", "eta_study",
    "FEModelResult", "fe_model_stage", "FE_MODEL_STAGE", "FEPassageResult", "FEStageResult",
    "fe_stage_result", "fe_passage_stage", "FE_PASSAGE_STAGE",
]
