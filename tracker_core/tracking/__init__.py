"""The tracker around the fit: observation, initialisation, the frame loop, outputs, evaluation.

- :mod:`~tracker_core.tracking.config`: :class:`TrackerConfig`, one frozen config of every stage,
  TOML in and out.
- :mod:`~tracker_core.tracking.observe`: per frame and camera, silhouette -> contour ->
  distance field -> skin blobs (:class:`Observer`); empty cameras are left out of the frame.
- :mod:`~tracker_core.tracking.locate`: where the people are (triangulated silhouette
  centroids, a floor occupancy map for several people).
- :mod:`~tracker_core.tracking.initialise`: the first pose of each person, from a file or from
  the silhouettes (posture and yaw candidates), with :mod:`~tracker_core.tracking.girths`
  matching the model's girths to the silhouettes, and
  :mod:`~tracker_core.tracking.proportions` its segment lengths over several frames.
- :mod:`~tracker_core.tracking.tracker`: :func:`track_step` (pure) and :class:`Tracker`
  (stateful).
- :mod:`~tracker_core.tracking.start`: how a track starts (given poses, travel headings, the
  alternative starts compared), shared by the offline and live trackers.
- :mod:`~tracker_core.tracking.recording_tracker`: :class:`RecordingTracker` runs a whole
  recording.
- :mod:`~tracker_core.tracking.outputs`: ``joints.trc``, ``poses.json``, ``diagnostics.csv``.
- :mod:`~tracker_core.tracking.evaluate`: joint errors against ground truth, silhouette IoU.
"""

from tracker_core.tracking.config import (
    BodyConfig,
    ClutterConfig,
    DivergenceConfig,
    InitConfig,
    ObserveConfig,
    PredictionConfig,
    RecoveryConfig,
    TrackerConfig,
    load_tracker_config,
    save_tracker_config,
    tracker_config_from_dict,
    tracker_config_to_dict,
)
from tracker_core.tracking.evaluate import (
    LOST_THRESHOLD_MM,
    AccuracyReport,
    accuracy_report,
    joint_errors_mm,
    match_persons,
    model_silhouette,
    silhouette_iou,
)
from tracker_core.tracking.proportions import (
    LENGTH_GROUPS,
    LengthCalibration,
    SampledFrame,
    calibrate_lengths,
    scaled_lengths,
)
from tracker_core.tracking.girths import GIRTH_GROUPS, body_model, calibrate_girths, girth_offsets
from tracker_core.tracking.initialise import (
    InitResult,
    candidate_poses,
    initialise,
    posture_pose,
    poses_from_file,
    symmetric_score,
)
from tracker_core.tracking.locate import (
    PersonLocation,
    locate_people,
    occupancy_map,
    silhouette_components,
    triangulate_rays,
)
from tracker_core.tracking.observe import (
    STAGES,
    CameraView,
    FrameObservation,
    Observer,
    StaticClutter,
    clutter_zone,
    learn_static_clutter,
    person_region,
)
from tracker_core.tracking.recover import ARM_POSTURES, recover_limbs, unexplained_fraction
from tracker_core.tracking.outputs import OutputPaths, marker_tracks, write_outputs
from tracker_core.tracking.recording_tracker import RecordingTracker
from tracker_core.tracking.start import file_body, state_from_poses, travel_headings
from tracker_core.tracking.tracker import (
    FrameResult,
    Tracker,
    TrackState,
    divergence_reason,
    anchor_masks,
    expected_masks,
    redetect,
    initial_state,
    predict_pose,
    predict_poses,
    predicted_poses,
    track_step,
)

__all__ = [
    "ARM_POSTURES", "GIRTH_GROUPS", "RecoveryConfig", "girth_offsets", "occupancy_map",
    "recover_limbs", "symmetric_score", "unexplained_fraction",
    "LOST_THRESHOLD_MM", "STAGES", "AccuracyReport", "BodyConfig", "CameraView", "ClutterConfig",
    "DivergenceConfig", "FrameObservation", "FrameResult", "InitConfig", "InitResult",
    "ObserveConfig", "Observer", "OutputPaths", "PersonLocation", "PredictionConfig",
    "RecordingTracker", "TrackState", "Tracker", "TrackerConfig", "accuracy_report",
    "body_model", "calibrate_girths", "candidate_poses", "divergence_reason", "anchor_masks", "expected_masks", "redetect",
    "file_body", "state_from_poses", "travel_headings",
    "LENGTH_GROUPS", "LengthCalibration", "SampledFrame", "calibrate_lengths", "scaled_lengths",
    "initial_state", "initialise", "joint_errors_mm", "learn_static_clutter",
    "load_tracker_config", "locate_people", "marker_tracks", "match_persons", "model_silhouette",
    "posture_pose", "poses_from_file", "predict_pose", "predict_poses", "predicted_poses",
    "StaticClutter", "clutter_zone", "person_region", "save_tracker_config", "silhouette_components",
    "silhouette_iou", "track_step", "tracker_config_from_dict", "tracker_config_to_dict",
    "triangulate_rays", "write_outputs",
]
