"""One frame's fit (method steps 4-8): model contour, forces, skin pulls, pose updates.

Entry points: :func:`fit_frame` (the loop) and :func:`fit_iteration` (one pure step, for
the workbench's "step one iteration" and the Rerun logger), configured by :class:`FitConfig`.
"""

from tracker_core.fitting.config import (
    N_ROOT,
    PAPER_GROUPS,
    UPDATE_METHODS,
    FitConfig,
    GroupGains,
    parameter_groups,
)
from tracker_core.fitting.fit import (
    BodyModel,
    CameraObservation,
    CameraRecord,
    FitResult,
    IterationRecord,
    PersonStep,
    fit_frame,
    fit_iteration,
    measure_residual,
)
from tracker_core.fitting.forces import ContourForces, contour_forces
from tracker_core.fitting.least_squares import (
    ResidualRows,
    huber_weights,
    least_squares_increment,
    least_squares_step,
    pinhole_jacobian,
)
from tracker_core.fitting.model_contour import MeshTopology, ModelContour, PosedMesh, project_model_contour
from tracker_core.fitting.motion import MotionBasis, point_jacobian
from tracker_core.fitting.paper_update import (
    ForcePoints,
    Increment,
    apply_increment,
    cap_increment,
    joint_moments,
    paper_increment,
    paper_step,
)
from tracker_core.fitting.skin_forces import (
    SkinPull,
    as_force_points,
    as_residual_rows,
    limb_chain,
    link_centres_in_link,
    skin_pulls,
)

__all__ = [
    "N_ROOT", "PAPER_GROUPS", "UPDATE_METHODS", "BodyModel", "CameraObservation", "CameraRecord",
    "ContourForces", "FitConfig", "FitResult", "ForcePoints", "GroupGains", "Increment",
    "IterationRecord", "MeshTopology", "ModelContour", "MotionBasis", "PersonStep", "PosedMesh",
    "ResidualRows", "SkinPull", "apply_increment", "as_force_points", "as_residual_rows",
    "cap_increment", "contour_forces", "fit_frame", "fit_iteration", "huber_weights",
    "joint_moments", "least_squares_increment", "least_squares_step", "limb_chain",
    "link_centres_in_link", "measure_residual", "paper_increment", "paper_step",
    "parameter_groups", "pinhole_jacobian", "point_jacobian", "project_model_contour",
    "skin_pulls",
]
