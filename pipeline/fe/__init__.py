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

The names above are imported on first use (PEP 562 module ``__getattr__``): importing
one submodule (``snc modes`` needs only the track model) does not import the contact
mechanics, the passage and the plotting with it.
"""

from pipeline.lazy import lazy_exports

# name -> the submodule that defines it; ``from pipeline.fe import X`` imports that module
_EXPORTS = {
    'Material': 'assembly',
    'assemble': 'assembly',
    'element_dofs': 'assembly',
    'element_matrices': 'assembly',
    'face_load': 'assembly',
    'rayleigh_beta': 'assembly',
    'spring_matrix': 'assembly',
    'HexMesh': 'mesh',
    'MeshQuality': 'mesh',
    'QuadMesh': 'mesh',
    'box_mesh': 'mesh',
    'dofs': 'mesh',
    'extrude': 'mesh',
    'graded_spacing': 'mesh',
    'mapped_block': 'mesh',
    'merge_coincident_nodes': 'mesh',
    'merge_quad_meshes': 'mesh',
    'mesh_quality': 'mesh',
    'rectangle_quads': 'mesh',
    'i_section_quads': 'section_mesh',
    'rail_section_quads': 'section_mesh',
    'Factor': 'solve',
    'ModalBasis': 'solve',
    'StaticSolver': 'solve',
    'TimeHistory': 'solve',
    'factorize': 'solve',
    'frf_direct': 'solve',
    'frf_modal': 'solve',
    'free_dofs': 'solve',
    'modal': 'solve',
    'modal_damping_ratios': 'solve',
    'modal_time_history': 'solve',
    'newmark': 'solve',
    'locate': 'strain',
    'strain_at': 'strain',
    'stress_at': 'strain',
    'voigt_to_tensor': 'strain',
    'SWITCH_RAIL': 'structure',
    'LinearStructure': 'structure',
    'RailPart': 'structure',
    'contact_weights': 'structure',
    'rail_part': 'structure',
    'rail_parts': 'structure',
    'structure_of': 'structure',
    'WheelInput': 'wheel_input',
    'WheelParams': 'wheel_input',
    'wheel_input_from_mbs': 'wheel_input',
    'FEPassage': 'passage',
    'PassageJob': 'passage',
    'simulate_fe_passage': 'passage',
    'superposed_modal_passages': 'passage',
    'point_responses': 'response',
    'response_points': 'response',
    'subsurface_under_wheel': 'response',
    'StiffnessChange': 'reanalysis',
    'full_reanalysis': 'reanalysis',
    'local_reference_receptance': 'reference',
    'reference_receptance_table': 'reference',
    'track_resonances_hz': 'reference',
    'Calibration': 'track_model',
    'DampingChange': 'track_model',
    'TrackFEModel': 'track_model',
    'assemble_track_fe': 'track_model',
    'build_track_fe': 'track_model',
    'calibrate_track_fe': 'track_model',
    'mesh_track_fe': 'track_model',
    'pad_modulus_Pa': 'track_model',
    'calibrated_track_fe': 'calibration',
    'eta_study': 'calibration',
    'FE_MODEL_STAGE': 'model_stage',
    'FEModelResult': 'model_stage',
    'fe_model_stage': 'model_stage',
    'FE_PASSAGE_STAGE': 'passage_stage',
    'FEPassageResult': 'passage_stage',
    'FEStageResult': 'passage_stage',
    'fe_passage_stage': 'passage_stage',
    'fe_stage_result': 'passage_stage',
}


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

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
