"""Synthetic footage: motions, an actor, a renderer and a recording writer.

``synthesize(out_folder, SynthConfig(...))`` renders a clothed actor (not the tracker's mesh)
in a textured room for a ring (or explicit layout) of calibrated cameras and writes a recording
folder with ground truth; :class:`SynthScene` renders frames in memory, with label images.
"""

from tracker_core.synth.actor import STYLES, Actor, ActorStyle, build_actor
from tracker_core.synth.config import CameraPlacement, SynthConfig
from tracker_core.synth.motions import Motion, make_motion
from tracker_core.synth.raster import (
    EMPTY,
    LABEL_PROP,
    Layer,
    LensWarp,
    Mesh,
    lambert,
    link_of_label,
    person_label,
    person_of_label,
    rasterize,
    render_layer,
)
from tracker_core.synth.rig_layout import rig_for_config, rig_from_placements, ring_placements
from tracker_core.synth.scene import Plate, Room, ShadowMap, chair_mesh, render_plate, shadow_map
from tracker_core.synth.writer import (
    RenderedView,
    SynthScene,
    SynthSummary,
    load_ground_truth_poses,
    synthesize,
)

__all__ = [
    "EMPTY",
    "LABEL_PROP",
    "STYLES",
    "Actor",
    "ActorStyle",
    "CameraPlacement",
    "Layer",
    "LensWarp",
    "Mesh",
    "Motion",
    "Plate",
    "RenderedView",
    "Room",
    "ShadowMap",
    "SynthConfig",
    "SynthScene",
    "SynthSummary",
    "build_actor",
    "chair_mesh",
    "lambert",
    "link_of_label",
    "load_ground_truth_poses",
    "make_motion",
    "person_label",
    "person_of_label",
    "rasterize",
    "render_layer",
    "render_plate",
    "rig_for_config",
    "rig_from_placements",
    "ring_placements",
    "shadow_map",
    "synthesize",
]
