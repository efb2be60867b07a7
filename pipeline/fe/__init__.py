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

from importlib import import_module

# name -> the module that defines it; ``from pipeline.fe import X`` imports that module
_EXPORTS = {
    'Material': 'pipeline.fe.assembly',
    'assemble': 'pipeline.fe.assembly',
    'element_dofs': 'pipeline.fe.assembly',
    'element_matrices': 'pipeline.fe.assembly',
    'face_load': 'pipeline.fe.assembly',
    'rayleigh_beta': 'pipeline.fe.assembly',
    'spring_matrix': 'pipeline.fe.assembly',
    'HexMesh': 'pipeline.fe.mesh',
    'MeshQuality': 'pipeline.fe.mesh',
    'QuadMesh': 'pipeline.fe.mesh',
    'box_mesh': 'pipeline.fe.mesh',
    'dofs': 'pipeline.fe.mesh',
    'extrude': 'pipeline.fe.mesh',
    'graded_spacing': 'pipeline.fe.mesh',
    'mapped_block': 'pipeline.fe.mesh',
    'merge_coincident_nodes': 'pipeline.fe.mesh',
    'merge_quad_meshes': 'pipeline.fe.mesh',
    'mesh_quality': 'pipeline.fe.mesh',
    'rectangle_quads': 'pipeline.fe.mesh',
    'i_section_quads': 'pipeline.fe.section_mesh',
    'rail_section_quads': 'pipeline.fe.section_mesh',
    'Factor': 'pipeline.fe.solve',
    'ModalBasis': 'pipeline.fe.solve',
    'StaticSolver': 'pipeline.fe.solve',
    'TimeHistory': 'pipeline.fe.solve',
    'factorize': 'pipeline.fe.solve',
    'frf_direct': 'pipeline.fe.solve',
    'frf_modal': 'pipeline.fe.solve',
    'free_dofs': 'pipeline.fe.solve',
    'modal': 'pipeline.fe.solve',
    'modal_damping_ratios': 'pipeline.fe.solve',
    'modal_time_history': 'pipeline.fe.solve',
    'newmark': 'pipeline.fe.solve',
    'locate': 'pipeline.fe.strain',
    'strain_at': 'pipeline.fe.strain',
    'stress_at': 'pipeline.fe.strain',
    'voigt_to_tensor': 'pipeline.fe.strain',
    'SWITCH_RAIL': 'pipeline.fe.structure',
    'LinearStructure': 'pipeline.fe.structure',
    'RailPart': 'pipeline.fe.structure',
    'contact_weights': 'pipeline.fe.structure',
    'rail_part': 'pipeline.fe.structure',
    'rail_parts': 'pipeline.fe.structure',
    'structure_of': 'pipeline.fe.structure',
    'WheelInput': 'pipeline.fe.wheel_input',
    'WheelParams': 'pipeline.fe.wheel_input',
    'wheel_input_from_mbs': 'pipeline.fe.wheel_input',
    'FEPassage': 'pipeline.fe.passage',
    'PassageJob': 'pipeline.fe.passage',
    'simulate_fe_passage': 'pipeline.fe.passage',
    'superposed_modal_passages': 'pipeline.fe.passage',
    'point_responses': 'pipeline.fe.response',
    'response_points': 'pipeline.fe.response',
    'subsurface_under_wheel': 'pipeline.fe.response',
    'StiffnessChange': 'pipeline.fe.reanalysis',
    'full_reanalysis': 'pipeline.fe.reanalysis',
    'local_reference_receptance': 'pipeline.fe.reference',
    'reference_receptance_table': 'pipeline.fe.reference',
    'track_resonances_hz': 'pipeline.fe.reference',
    'Calibration': 'pipeline.fe.track_model',
    'DampingChange': 'pipeline.fe.track_model',
    'TrackFEModel': 'pipeline.fe.track_model',
    'assemble_track_fe': 'pipeline.fe.track_model',
    'build_track_fe': 'pipeline.fe.track_model',
    'calibrate_track_fe': 'pipeline.fe.track_model',
    'mesh_track_fe': 'pipeline.fe.track_model',
    'pad_modulus_Pa': 'pipeline.fe.track_model',
    'calibrated_track_fe': 'pipeline.fe.calibration',
    'eta_study': 'pipeline.fe.calibration',
    'FE_MODEL_STAGE': 'pipeline.fe.model_stage',
    'FEModelResult': 'pipeline.fe.model_stage',
    'fe_model_stage': 'pipeline.fe.model_stage',
    'FE_PASSAGE_STAGE': 'pipeline.fe.passage_stage',
    'FEPassageResult': 'pipeline.fe.passage_stage',
    'FEStageResult': 'pipeline.fe.passage_stage',
    'fe_passage_stage': 'pipeline.fe.passage_stage',
    'fe_stage_result': 'pipeline.fe.passage_stage',
}


def __getattr__(name):
    """The exported name ``name``, importing its module on first use (PEP 562)."""
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module 'pipeline.fe' has no attribute {name!r}")
    value = getattr(import_module(mod), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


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
