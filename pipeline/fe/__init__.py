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
    fe_stage_result, fe_passage_stage, FE_PASSAGE_STAGE.

Names are imported on first use (:func:`pipeline.lazy.lazy_exports`), so that a command
needing one module (`snc modes`: the track model) does not import the stages, the runner
and pandas with it.
"""

from pipeline.lazy import lazy_exports

#: public name -> the module defining it
_EXPORTS = {
    # solve
    "Factor": "solve",
    # mesh
    "HexMesh": "mesh",
    # assembly
    "Material": "assembly",
    # mesh
    "MeshQuality": "mesh",
    # solve
    "ModalBasis": "solve",
    # mesh
    "QuadMesh": "mesh",
    # solve
    "StaticSolver": "solve",
    "TimeHistory": "solve",
    # assembly
    "assemble": "assembly",
    # mesh
    "box_mesh": "mesh",
    "dofs": "mesh",
    # assembly
    "element_dofs": "assembly",
    "element_matrices": "assembly",
    # mesh
    "extrude": "mesh",
    # assembly
    "face_load": "assembly",
    # solve
    "factorize": "solve",
    "free_dofs": "solve",
    "frf_direct": "solve",
    "frf_modal": "solve",
    # mesh
    "graded_spacing": "mesh",
    # section_mesh
    "i_section_quads": "section_mesh",
    # strain
    "locate": "strain",
    # mesh
    "mapped_block": "mesh",
    "merge_coincident_nodes": "mesh",
    "merge_quad_meshes": "mesh",
    "mesh_quality": "mesh",
    # solve
    "modal": "solve",
    "modal_damping_ratios": "solve",
    "modal_time_history": "solve",
    "newmark": "solve",
    # section_mesh
    "rail_section_quads": "section_mesh",
    # assembly
    "rayleigh_beta": "assembly",
    # mesh
    "rectangle_quads": "mesh",
    # assembly
    "spring_matrix": "assembly",
    # strain
    "strain_at": "strain",
    "stress_at": "strain",
    "voigt_to_tensor": "strain",
    # structure
    "SWITCH_RAIL": "structure",
    "LinearStructure": "structure",
    "RailPart": "structure",
    "contact_weights": "structure",
    "rail_part": "structure",
    "rail_parts": "structure",
    "structure_of": "structure",
    "SUBSTRUCTURES": "structure",
    "part_key": "structure",
    "named_nodes": "structure",
    "rail_seat_nodes": "structure",
    "as_csr": "structure",
    # wheel_input
    "WheelInput": "wheel_input",
    "WheelParams": "wheel_input",
    "wheel_input_from_mbs": "wheel_input",
    "GRAVITY_MPS2": "wheel_input",
    "unique_times": "wheel_input",
    # passage
    "FEPassage": "passage",
    "PassageJob": "passage",
    "simulate_fe_passage": "passage",
    "superposed_modal_passages": "passage",
    "synthetic_mbs_tables": "passage",
    "LOADS": "passage",
    "METHODS": "passage",
    "SharedContact": "passage",
    "running_range": "passage",
    # response
    "point_responses": "response",
    "response_points": "response",
    "subsurface_under_wheel": "response",
    "ResponsePoints": "response",
    "PointResponse": "response",
    "SubsurfaceProfile": "response",
    "rail_response_points": "response",
    "static_point_response": "response",
    "principal_shear": "response",
    # reanalysis
    "StiffnessChange": "reanalysis",
    "full_reanalysis": "reanalysis",
    "UpdatedStructure": "reanalysis",
    "RitzSolution": "reanalysis",
    "ritz_solution": "reanalysis",
    "ChangeColumns": "reanalysis",
    "damping_products": "reanalysis",
    "change_columns": "reanalysis",
    "apply_change": "reanalysis",
    "reanalysis": "reanalysis",
    "WoodburySolver": "reanalysis",
    # reference
    "local_reference_receptance": "reference",
    "reference_receptance_table": "reference",
    "track_resonances_hz": "reference",
    "DAMPING_MODELS": "reference",
    "PLAIN_LINE_SECTIONS": "reference",
    "plain_line_omegas_rad_per_s": "reference",
    # track_model
    "Calibration": "track_model",
    "DampingChange": "track_model",
    "TrackFEModel": "track_model",
    "assemble_track_fe": "track_model",
    "build_track_fe": "track_model",
    "calibrate_track_fe": "track_model",
    "mesh_track_fe": "track_model",
    "pad_modulus_Pa": "track_model",
    "ELEMENT_ORDERS": "track_model",
    "TrackParts": "track_model",
    "TrackMesh": "track_model",
    "TrackMaterials": "track_model",
    "RailpadCalibration": "track_model",
    "BaseplatePadCalibration": "track_model",
    "SeatCalibration": "track_model",
    "SeatIteration": "track_model",
    "SleeperCalibration": "track_model",
    "RailEnds": "track_model",
    "MeshRecord": "track_model",
    "SwitchRailCalibration": "track_model",
    "ChairSeatCalibration": "track_model",
    "ChairSeatIteration": "track_model",
    "seat_stiffness_N_per_m": "track_model",
    "select_sleepers": "track_model",
    "grid_block": "track_model",
    "QUALITY_LIMITS": "track_model",
    "switch_side_rail": "track_model",
    "DEFAULT_ETA": "track_model",
    "PAD_DAMPING_ETA": "track_model",
    "PAD_DAMPING_DECLARED": "track_model",
    "declared_pad_beta_s": "track_model",
    "MATERIAL_NAMES": "track_model",
    "CHAIR_CLEARANCE_M": "track_model",
    "CHAIR_PAD_THICKNESS_M": "track_model",
    "SHELF_BOTTOM_Z_M": "track_model",
    "RIGID_SLEEPER_YOUNG_SCALE": "track_model",
    "CLIP_STIFFNESS_N_PER_M": "track_model",
    "fastening_clips": "track_model",
    "two_node_springs": "track_model",
    # calibration
    "calibrated_track_fe": "calibration",
    "eta_study": "calibration",
    "receptance_misfit_db": "calibration",
    "choose_eta": "calibration",
    "calibration_record": "calibration",
    "seat_static_test": "calibration",
    "SEAT_TEST_LOADS_N": "calibration",
    # model_stage
    "FEModelResult": "model_stage",
    "fe_model_stage": "model_stage",
    "FE_MODEL_STAGE": "model_stage",
    "fe_region": "model_stage",
    "crossing_centre": "model_stage",
    "fe_model_key": "model_stage",
    "FE_MODEL_SECTIONS": "model_stage",
    "N_FIGURE_ETAS": "model_stage",
    "figure_etas": "model_stage",
    "picklable_model": "model_stage",
    # passage_stage
    "FEPassageResult": "passage_stage",
    "FEStageResult": "passage_stage",
    "fe_stage_result": "passage_stage",
    "fe_passage_stage": "passage_stage",
    "FE_PASSAGE_STAGE": "passage_stage",
    "fe_rail_part": "passage_stage",
    "rms_m": "passage_stage",
    "RIGID_N_MODES": "passage_stage",
    "SUBSURFACE_DEPTH_M": "passage_stage",
    "mbs_contact_patch": "passage_stage",
    "crown_patch": "passage_stage",
    "patch_subsurface": "passage_stage",
    "plot_patch_subsurface": "passage_stage",
    "PATCH_COLUMNS": "passage_stage",
    "peak_depth_m": "passage_stage",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
