"""The 15 output markers, named as Pose2Sim names them, and where they sit on the model.

Each marker is a fixed point of one link: a rest landmark of
:func:`tracker_core.body.dimensions.rest_landmarks` carried rigidly by that link.

========== ============== =================================================================
marker     link           point
========== ============== =================================================================
Hip        pelvis         pelvis centre, midway between the hip joints (the root origin)
RHip/LHip  r/l_thigh      hip joint centre
RKnee      r/l_shank      knee joint centre
RAnkle     r/l_foot       ankle joint centre
Neck       head           neck joint: the base of the neck, on the torso's axis
Head       head           centre of the head (midway between chin level and crown)
RShoulder  r/l_upper_arm  shoulder joint centre
RElbow     r/l_forearm    elbow joint centre
RWrist     r/l_hand       wrist joint centre
========== ============== =================================================================

(``L...`` markers mirror the ``R...`` ones.) Joint markers sit at the origin of the link the
joint moves, so they are exactly the joint positions of forward kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracker_core.body.dimensions import BodyDimensions, rest_landmarks, rest_link_origins
from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import BodyModelError

MARKER_NAMES: tuple[str, ...] = (
    "Hip", "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "Neck", "Head",
    "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist",
)
"""Pose2Sim marker names, in the order of ``Kinematics.markers`` and of TRC columns."""


@dataclass(frozen=True)
class MarkerSpec:
    """A marker: the rest ``landmark`` (a key of ``rest_landmarks``) carried by ``link``."""

    name: str
    link: str
    landmark: str


MARKER_SPECS: tuple[MarkerSpec, ...] = (
    MarkerSpec("Hip", "pelvis", "pelvis_centre"),
    MarkerSpec("RHip", "r_thigh", "r_hip"),
    MarkerSpec("RKnee", "r_shank", "r_knee"),
    MarkerSpec("RAnkle", "r_foot", "r_ankle"),
    MarkerSpec("LHip", "l_thigh", "l_hip"),
    MarkerSpec("LKnee", "l_shank", "l_knee"),
    MarkerSpec("LAnkle", "l_foot", "l_ankle"),
    MarkerSpec("Neck", "head", "neck"),
    MarkerSpec("Head", "head", "head_centre"),
    MarkerSpec("RShoulder", "r_upper_arm", "r_shoulder"),
    MarkerSpec("RElbow", "r_forearm", "r_elbow"),
    MarkerSpec("RWrist", "r_hand", "r_wrist"),
    MarkerSpec("LShoulder", "l_upper_arm", "l_shoulder"),
    MarkerSpec("LElbow", "l_forearm", "l_elbow"),
    MarkerSpec("LWrist", "l_hand", "l_wrist"),
)


def marker_offsets(skeleton: Skeleton, dims: BodyDimensions,
                   specs: tuple[MarkerSpec, ...] = MARKER_SPECS) -> tuple[np.ndarray, np.ndarray]:
    """Where each marker sits in its link frame.

    Parameters
    ----------
    skeleton : Skeleton
    dims : BodyDimensions
    specs : tuple of MarkerSpec

    Returns
    -------
    links : ndarray of shape (M,), intp
        Link index of each marker.
    offsets_in_link : ndarray of shape (M, 3), float64, metres, link frame
    """
    marks = rest_landmarks(dims)
    origins = rest_link_origins(skeleton, dims)
    links = np.array([skeleton.link_index(m.link) for m in specs], dtype=np.intp)
    for m in specs:
        if m.landmark not in marks:
            raise BodyModelError("markers", m.name, f"unknown landmark {m.landmark!r}",
                                 f"one of {', '.join(marks)}")
    points = np.array([marks[m.landmark] for m in specs]).reshape(-1, 3)
    return links, points - origins[links]
