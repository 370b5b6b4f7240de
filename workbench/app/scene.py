"""The workbench's 3D scene in viser: floor, camera frustums, bodies, skeletons, gizmos.

:func:`build_scene` adds every node once; afterwards the server only assigns to the handles
(``mesh.vertices = ...``, ``frustum.image = ...``, ``skeleton.points = ...``) inside
``with server.atomic():``, so moving to another frame sends vertex and image updates, never a
new scene. Scene tree (world frame: metres, Z up, floor z = 0)::

    /lights/hemisphere           fill light (with viser's default lights, no shadows; see
                                 :func:`configure_lighting`)
    /floor                       grid on z = 0
    /cameras/<cam>               frustum at world_from_camera, showing the camera's picture
    /persons/P<k>/mesh           body surface, one colour per person
    /persons/P<k>/skeleton       stick figure through the 15 markers
    /persons/P<k>/markers        the 15 markers
    /ground_truth/P<k>/skeleton  ghost stick figure (recordings with ground truth)
    /ground_truth/P<k>/markers
    /gizmo/root, /gizmo/joint    transform controls of the chosen person's root and joint

Poses are converted to viser's wxyz quaternions here and in :mod:`workbench.app.posing` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import viser

from tracker_core.body import MARKER_NAMES
from tracker_core.geometry.rig import CameraRig
from workbench.app.posing import MARKER_BONES, bone_segments, wxyz_from_matrix
from workbench.app.render import GHOST_COLOUR, person_colour

__all__ = ["SceneHandles", "build_scene", "configure_lighting", "place_gizmos", "update_frustums",
           "update_ghosts",
           "update_persons"]

_HIDDEN_SEGMENTS = np.zeros((1, 2, 3), np.float32)
_HIDDEN_POINTS = np.zeros((1, 3), np.float32)


@dataclass(eq=False)
class SceneHandles:
    """Every scene node the workbench updates."""

    floor: viser.GridHandle
    frustums: dict[str, viser.CameraFrustumHandle]
    meshes: list[viser.MeshHandle]
    skeletons: list[viser.LineSegmentsHandle]
    markers: list[viser.PointCloudHandle]
    ghost_skeletons: list[viser.LineSegmentsHandle]
    ghost_markers: list[viser.PointCloudHandle]
    root_gizmo: viser.TransformControlsHandle
    joint_gizmo: viser.TransformControlsHandle


def _grid_extent(rig: CameraRig) -> float:
    centres = np.array([c.centre_in_world[:2] for c in rig])
    return float(max(4.0, 2.0 * math.ceil(np.abs(centres).max() + 1.0)))


def configure_lighting(scene: viser.SceneApi) -> None:
    """Light the scene cheaply: viser's default directional lights without shadows, and a
    hemisphere light instead of its default image-based (environment map) lighting.

    The browser draws the 3D view with WebGL, which on a machine without a GPU is software
    (SwiftShader) and draws every frame on the CPU. There the defaults -- cascaded shadow maps
    of the main light and environment-map lighting of every lit surface -- make up most of
    a frame's cost (the body mesh lit by the environment map alone several times the cost of
    the rest of the scene); the body reads as well with a hemisphere light.
    """
    scene.configure_default_lights(enabled=True, cast_shadow=False)
    scene.configure_environment_map(None)
    scene.add_light_hemisphere("/lights/hemisphere", sky_color=(255, 255, 255),
                               ground_color=(120, 120, 130), intensity=1.2, position=(0.0, 0.0, 1.0))


def build_scene(server: viser.ViserServer, rig: CameraRig, *, n_persons: int, faces: np.ndarray,
                n_vertices: int, n_ghosts: int, thumbnail: Sequence[np.ndarray]) -> SceneHandles:
    """Add the scene (module docstring) and return its handles.

    Parameters
    ----------
    server : viser.ViserServer
    rig : CameraRig
        Frustums at ``world_from_camera``; fov from ``fy`` and the image height.
    n_persons : int
    faces : ndarray of shape (F, 3), int
        The body mesh's faces (every person's mesh has the same topology).
    n_vertices : int
    n_ghosts : int
        Ground-truth persons (0: no ground truth).
    thumbnail : sequence of ndarray (h, w, 3) uint8
        A first picture per camera (rig order).
    """
    scene = server.scene
    scene.set_up_direction("+z")
    configure_lighting(scene)
    extent = _grid_extent(rig)
    floor = scene.add_grid("/floor", width=extent, height=extent, plane="xy", cell_size=0.5,
                           section_size=1.0, position=(0.0, 0.0, 0.0))
    frustums = {}
    for cam, image in zip(rig, thumbnail):
        fov = 2.0 * math.atan2(cam.height / 2.0, cam.fy)
        world_from_camera = cam.world_from_camera
        frustums[cam.name] = scene.add_camera_frustum(
            f"/cameras/{cam.name}", fov=fov, aspect=cam.width / cam.height, scale=0.35,
            image=image, format="jpeg", jpeg_quality=70, color=(60, 60, 60), thickness=0.01,
            wxyz=wxyz_from_matrix(world_from_camera[:3, :3]), position=world_from_camera[:3, 3])
        scene.add_label(f"/cameras/{cam.name}/label", cam.name, position=(0.0, 0.0, -0.05))
    zeros = np.zeros((n_vertices, 3), np.float32)
    meshes, skeletons, markers = [], [], []
    for p in range(n_persons):
        colour = person_colour(p)
        meshes.append(scene.add_mesh_simple(f"/persons/P{p + 1}/mesh", zeros, np.asarray(faces),
                                            color=colour, opacity=0.85, cast_shadow=False,
                                            receive_shadow=False, visible=False))
        skeletons.append(scene.add_line_segments(
            f"/persons/P{p + 1}/skeleton", np.zeros((len(MARKER_BONES), 2, 3), np.float32),
            colour, thickness=0.015, visible=False))
        markers.append(scene.add_point_cloud(
            f"/persons/P{p + 1}/markers", np.zeros((len(MARKER_NAMES), 3), np.float32), colour,
            point_size=0.035, point_shape="circle", visible=False))
    ghost_skeletons, ghost_markers = [], []
    for p in range(n_ghosts):
        ghost_skeletons.append(scene.add_line_segments(
            f"/ground_truth/P{p + 1}/skeleton", np.zeros((len(MARKER_BONES), 2, 3), np.float32),
            GHOST_COLOUR, thickness=0.01, visible=False))
        ghost_markers.append(scene.add_point_cloud(
            f"/ground_truth/P{p + 1}/markers", np.zeros((len(MARKER_NAMES), 3), np.float32),
            GHOST_COLOUR, point_size=0.025, point_shape="circle", visible=False))
    root_gizmo = scene.add_transform_controls("/gizmo/root", scale=0.4, visible=False,
                                              depth_test=False)
    joint_gizmo = scene.add_transform_controls("/gizmo/joint", scale=0.25, visible=False,
                                               disable_axes=True, disable_sliders=True,
                                               depth_test=False)
    return SceneHandles(floor, frustums, meshes, skeletons, markers, ghost_skeletons,
                        ghost_markers, root_gizmo, joint_gizmo)


def _set_segments(handle: viser.LineSegmentsHandle, segments: np.ndarray) -> None:
    if len(segments):
        handle.points = segments.astype(np.float32)
        handle.visible = True
    else:
        handle.visible = False


def update_persons(handles: SceneHandles, vertices: Sequence[np.ndarray | None],
                   markers: Sequence[np.ndarray | None], *, show_mesh: bool = True) -> None:
    """Move each person's mesh (V, 3), skeleton and markers (15, 3) (metres, world); a None
    entry hides that person."""
    for p, (mesh, lines, points) in enumerate(zip(handles.meshes, handles.skeletons, handles.markers)):
        v = vertices[p] if p < len(vertices) else None
        m = markers[p] if p < len(markers) else None
        if v is not None and show_mesh:
            mesh.vertices = np.asarray(v, np.float32)
            mesh.visible = True
        else:
            mesh.visible = False
        if m is None:
            lines.visible = points.visible = False
            continue
        _set_segments(lines, bone_segments(m))
        points.points = np.asarray(m, np.float32)
        points.visible = True


def update_ghosts(handles: SceneHandles, markers: Sequence[np.ndarray | None], *, visible: bool) -> None:
    """Show the ground truth's (15, 3) markers per person (NaN cells are left out)."""
    for p, (lines, points) in enumerate(zip(handles.ghost_skeletons, handles.ghost_markers)):
        m = markers[p] if p < len(markers) else None
        if m is None or not visible:
            lines.visible = points.visible = False
            continue
        _set_segments(lines, bone_segments(m))
        ok = np.isfinite(m).all(axis=1)
        points.points = np.asarray(m[ok] if ok.any() else _HIDDEN_POINTS, np.float32)
        points.visible = bool(ok.any())


def update_frustums(handles: SceneHandles, images: dict[str, np.ndarray]) -> None:
    """Show a picture (h, w, 3) uint8 RGB on each named camera's frustum."""
    for name, image in images.items():
        handles.frustums[name].image = image


def place_gizmos(handles: SceneHandles, root: np.ndarray | None, joint: np.ndarray | None) -> None:
    """Put the root and joint gizmos at ``world_from_gizmo`` (4, 4) transforms; None hides one."""
    for gizmo, t in ((handles.root_gizmo, root), (handles.joint_gizmo, joint)):
        if t is None:
            gizmo.visible = False
            continue
        gizmo.position = np.asarray(t[:3, 3], np.float64)
        gizmo.wxyz = wxyz_from_matrix(t[:3, :3])
        gizmo.visible = True
