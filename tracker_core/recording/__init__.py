"""The recording folder (Pose2Sim's trial layout): cameras, synchronised frames, plates, ground truth.

``load_recording(folder)`` is the entry point; ``format_inspect`` is what ``fieldtrack inspect``
prints. Frames are (H, W, 3) uint8 RGB; cameras are in the calibration's (rig) order.
"""

from tracker_core.recording.background import load_plate, median_plate, plate_frame_indices
from tracker_core.recording.frames import FrameSource, ImageFolderFrames, VideoFrames, probe_video, read_image
from tracker_core.recording.layout import RecordingLayout, find_layout, natural_key
from tracker_core.recording.meta import RecordingMeta, load_meta, write_meta
from tracker_core.recording.multiview import MultiViewFrames
from tracker_core.recording.recording import Recording, load_recording
from tracker_core.recording.summary import format_inspect

__all__ = [
    "FrameSource",
    "ImageFolderFrames",
    "MultiViewFrames",
    "Recording",
    "RecordingLayout",
    "RecordingMeta",
    "VideoFrames",
    "find_layout",
    "format_inspect",
    "load_meta",
    "load_plate",
    "load_recording",
    "median_plate",
    "natural_key",
    "plate_frame_indices",
    "probe_video",
    "read_image",
    "write_meta",
]
