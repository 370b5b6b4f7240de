"""Entity paths, colours and the default viewer layout of fieldtrack's Rerun recordings.

The paths mirror the scene tree (Rerun's convention), written once here for the sink, the
blueprint and the tests::

    /                               world: ViewCoordinates RIGHT_HAND_Z_UP (static)
    /cam01                          Transform3D world_from_camera (static)
    /cam01/image                    Pinhole (static); EncodedImage JPEG per frame
    /cam01/image/silhouette         SegmentationImage (class 1 = person) per frame
    /cam01/image/contour            LineStrips2D: the observed contour, per frame
    /cam01/image/field              Transform3D scale (static); DepthImage |T| per frame
    /cam01/image/model_contour      Points2D coloured by T, per iteration
    /cam01/image/forces             Arrows2D, per iteration
    /person1/mesh/<link>            Mesh3D in the link frame (static); Transform3D
                                    world_from_link per (k-th) iteration and result
    /person1/skeleton               LineStrips3D bones, per iteration + result
    /person1/joints                 Points3D markers with names, per iteration + result
    /person1/moments                Arrows3D per-joint moments, per iteration
    /person1/updates                Arrows3D joint axis x dphi, per iteration
    /fit/person1/dphi               BarChart of the step per DOF, per iteration
    /fit/residual_px                Scalars, per iteration
    /fit/iterations                 Scalars, per frame
    /residual_px/all, /residual_px/cam01   Scalars, per frame (as diagnostics.csv)
    /timing_secs/<stage>            Scalars, seconds per stage, per frame
    /events                         TextLog (re-initialisations...)
    /config                         TextDocument (static)

2D entities are in the image's pixels, Rerun's way: pixel (0, 0) spans [0, 1] x [0, 1], so
fieldtrack's (u, v) is logged as (u + 0.5, v + 0.5) (and the Pinhole's cx, cy with it).

Timelines: ``frame`` (recording frame index) and ``iteration``, a counter over the whole
run that gives each fit iteration its own tick: frame ``i``'s observation is logged at the
tick of its first iteration, its result one tick after its last. Scrubbing ``iteration``
steps through every iteration of every frame in order; on ``frame`` each frame shows its
last iteration and its result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import rerun.blueprint as rrb

__all__ = [
    "CONFIG",
    "EVENTS",
    "FIT",
    "FRAME_TIMELINE",
    "ITERATION_TIMELINE",
    "RESIDUAL",
    "TIMING",
    "PERSON_COLOURS",
    "CameraPaths",
    "PersonPaths",
    "colour_by_T",
    "default_blueprint",
]

FRAME_TIMELINE = "frame"
ITERATION_TIMELINE = "iteration"
RESIDUAL = "/residual_px"
TIMING = "/timing_secs"
FIT = "/fit"
EVENTS = "/events"
CONFIG = "/config"


#: RGB per person (cycled).
PERSON_COLOURS = ((255, 140, 0), (0, 160, 255), (80, 200, 80), (220, 60, 200))


def colour_by_T(T: np.ndarray, kept: np.ndarray, *, scale_px: float = 10.0) -> np.ndarray:
    """Diverging colours of signed field values: blue inside (T < 0), white on, red outside.

    Parameters
    ----------
    T : ndarray of shape (N,), px
    kept : ndarray of shape (N,), bool
        Dropped points are grey.
    scale_px : float, keyword-only
        ``|T|`` at which the colour saturates.

    Returns
    -------
    ndarray of shape (N, 3), uint8 RGB
    """
    t = np.clip(np.asarray(T, np.float64) / scale_px, -1.0, 1.0)[:, None]
    white = np.array([240.0, 240.0, 240.0])
    blue, red = np.array([30.0, 90.0, 255.0]), np.array([255.0, 40.0, 20.0])
    rgb = np.where(t < 0, white - t * (blue - white), white + t * (red - white))
    out = rgb.round().astype(np.uint8)
    out[~np.asarray(kept, bool)] = (128, 128, 128)
    return out


@dataclass(frozen=True)
class CameraPaths:
    """Entity paths of one camera (``name`` as in the rig)."""

    name: str

    @property
    def root(self) -> str:
        return f"/{self.name}"

    @property
    def image(self) -> str:
        return f"/{self.name}/image"

    @property
    def silhouette(self) -> str:
        return f"{self.image}/silhouette"

    @property
    def contour(self) -> str:
        return f"{self.image}/contour"

    @property
    def field(self) -> str:
        return f"{self.image}/field"

    @property
    def model_contour(self) -> str:
        return f"{self.image}/model_contour"

    @property
    def forces(self) -> str:
        return f"{self.image}/forces"

    @property
    def residual(self) -> str:
        return f"{RESIDUAL}/{self.name}"


@dataclass(frozen=True)
class PersonPaths:
    """Entity paths of one person (``index`` 0-based; paths count from 1: ``/person1``)."""

    index: int

    @property
    def root(self) -> str:
        return f"/person{self.index + 1}"

    @property
    def mesh(self) -> str:
        return f"{self.root}/mesh"

    def link(self, name: str) -> str:
        """The mesh piece of one link (skeleton link name), posed by its Transform3D."""
        return f"{self.mesh}/{name}"

    @property
    def skeleton(self) -> str:
        return f"{self.root}/skeleton"

    @property
    def joints(self) -> str:
        return f"{self.root}/joints"

    @property
    def moments(self) -> str:
        return f"{self.root}/moments"

    @property
    def updates(self) -> str:
        return f"{self.root}/updates"

    @property
    def dphi(self) -> str:
        return f"{FIT}/person{self.index + 1}/dphi"


def _camera_tabs(name: str) -> rrb.Tabs:
    cam = CameraPaths(name)
    overlays = rrb.Spatial2DView(name=name, origin=cam.image,
                                 contents=["+ $origin/**", f"- {cam.field}/**"])
    field = rrb.Spatial2DView(name=f"{name} field", origin=cam.image,
                              contents=[f"+ {cam.field}/**", f"+ {cam.model_contour}",
                                        f"+ {cam.forces}", f"+ {cam.contour}"])
    return rrb.Tabs(overlays, field, name=name)


def default_blueprint(camera_names: Sequence[str], *, grid_columns: int = 2,
                      eye_in_world: Sequence[float] | None = None,
                      look_at_in_world: Sequence[float] | None = None) -> rrb.Blueprint:
    """The layout a recording opens on.

    Left: the 3D view (cameras, bodies, moments) above tabs of plots (residual per camera,
    fit residual per iteration, seconds per stage, iterations, the config). Right: a grid
    with one tab group per camera: the image with silhouette, contours and forces, and the
    distance field with the model contour. The time panel starts on the ``frame`` timeline.

    Parameters
    ----------
    camera_names : sequence of str
    grid_columns : int, keyword-only
    eye_in_world, look_at_in_world : (3,) metres, world, keyword-only, optional
        Where the 3D view's eye starts and what it looks at (default: the viewer's choice).
    """
    names = list(camera_names)
    hidden_fields = [f"- {CameraPaths(n).field}/**" for n in names]
    eye = None
    if eye_in_world is not None and look_at_in_world is not None:
        eye = rrb.EyeControls3D(position=list(map(float, eye_in_world)),
                                look_target=list(map(float, look_at_in_world)), eye_up=[0.0, 0.0, 1.0])
    view3d = rrb.Spatial3DView(name="3D", origin="/", contents=["+ /**", *hidden_fields],
                               eye_controls=eye)
    plots = rrb.Tabs(
        rrb.TimeSeriesView(name="residual (px)", origin=RESIDUAL),
        rrb.TimeSeriesView(name="fit residual per iteration (px)", origin=f"{FIT}/residual_px"),
        rrb.TimeSeriesView(name="seconds per stage", origin=TIMING),
        rrb.TimeSeriesView(name="iterations", origin=f"{FIT}/iterations"),
        rrb.BarChartView(name="joint updates (rad)", origin=FIT,
                         contents=["+ $origin/**", f"- {FIT}/residual_px", f"- {FIT}/iterations"]),
        rrb.TextLogView(name="events", origin=EVENTS),
        rrb.TextDocumentView(name="config", origin=CONFIG),
        name="plots",
    )
    left = rrb.Vertical(view3d, plots, row_shares=[3, 2])
    right = rrb.Grid(*[_camera_tabs(n) for n in names], grid_columns=max(1, grid_columns),
                     name="cameras")
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[1, 1]),
        rrb.TimePanel(timeline=FRAME_TIMELINE, state="collapsed", play_state="following"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )
