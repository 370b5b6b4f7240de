"""The browser workbench: a viser server on one recording (``fieldtrack serve``).

Modules (pure ones first, viser only in ``scene``, ``gui`` and ``server``):

- :mod:`~workbench.app.state`: :class:`WorkbenchState`, the model (frame, track, edits, config);
- :mod:`~workbench.app.posing`: gizmo frames <-> poses, marker bones, wxyz quaternions;
- :mod:`~workbench.app.overlays`: colourised fields, contours, forces, skeletons on images;
- :mod:`~workbench.app.render`: one camera's picture from its layers;
- :mod:`~workbench.app.frames`: display-sized frame cache and its prefetcher;
- :mod:`~workbench.app.engine`: observation, fitting and tracking for the UI;
- :mod:`~workbench.app.track_files`: a ``fieldtrack track`` folder read back and saved;
- :mod:`~workbench.app.live`: ``serve --live``: live frames fed into a ring of timeline slots;
- :mod:`~workbench.app.worker`: background jobs;
- :mod:`~workbench.app.scene`, :mod:`~workbench.app.gui`: the viser scene and controls;
- :mod:`~workbench.app.actions`, :mod:`~workbench.app.server`: :class:`WorkbenchServer`.
"""

from workbench.app.engine import Engine
from workbench.app.server import WorkbenchServer, load_ground_truth
from workbench.app.state import CHANGE_KINDS, FLAGS, VIEWS, StartPoint, WorkbenchState, config_value, config_with
from workbench.app.track_files import LoadedTrack, has_track, load_track, save_track

__all__ = [
    "CHANGE_KINDS",
    "FLAGS",
    "VIEWS",
    "Engine",
    "LoadedTrack",
    "StartPoint",
    "WorkbenchServer",
    "WorkbenchState",
    "config_value",
    "config_with",
    "has_track",
    "load_ground_truth",
    "load_track",
    "save_track",
]
