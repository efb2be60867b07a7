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
Passage, responses, faults (:mod:`pipeline.fe.passage`, :mod:`pipeline.fe.response`,
:mod:`pipeline.fe.faults`)
    WheelParams, WheelInput, FEPassage, simulate_fe_passage, wheel_input_from_mbs,
    response_points, point_responses, subsurface_under_wheel.
Re-analysis of a structural change (:mod:`pipeline.fe.reanalysis`; the faults that make
the changes are :mod:`pipeline.faults.structural`)
    StiffnessChange, reanalysis, full_reanalysis.
Response provider of the sensors stage (:mod:`pipeline.fe.provider`)
    FEResponseProvider, FEWheel, fe_setup.
Stage (:mod:`pipeline.fe.stage`; imported lazily, it pulls in the runner)
    FEStageResult, fe_stage, FE_STAGE.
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
from pipeline.fe.passage import FEPassage, simulate_fe_passage
from pipeline.fe.wheel_input import WheelInput, WheelParams, wheel_input_from_mbs
from pipeline.fe.response import point_responses, response_points, subsurface_under_wheel
from pipeline.fe.reanalysis import StiffnessChange, full_reanalysis, reanalysis

__all__ = [
    "Factor", "HexMesh", "Material", "MeshQuality", "ModalBasis", "QuadMesh", "StaticSolver",
    "TimeHistory", "assemble", "box_mesh", "dofs", "element_dofs", "element_matrices",
    "extrude", "face_load", "factorize", "free_dofs", "frf_direct", "frf_modal",
    "graded_spacing", "i_section_quads", "locate", "mapped_block", "merge_coincident_nodes",
    "merge_quad_meshes", "mesh_quality", "modal", "modal_damping_ratios",
    "modal_time_history", "newmark", "rail_section_quads", "rayleigh_beta",
    "rectangle_quads", "spring_matrix", "strain_at", "stress_at", "voigt_to_tensor",
    "FEPassage", "WheelInput", "WheelParams", "simulate_fe_passage", "wheel_input_from_mbs",
    "point_responses", "response_points", "subsurface_under_wheel",
    "StiffnessChange", "full_reanalysis", "reanalysis",
    "FEStageResult", "fe_stage", "FE_STAGE",
]


def __getattr__(name):
    if name in ("FEStageResult", "fe_stage", "FE_STAGE"):
        from pipeline.fe import stage
        return getattr(stage, name)
    raise AttributeError(f"module 'pipeline.fe' has no attribute {name!r}")
