"""The static set: a textured room (floor, walls, ceiling), the floor shadow and the chair.

The room is ray-cast per pixel, so it is geometrically exact for any camera including lens
distortion (colour is cast on the camera's pinhole canvas and warped by its
:class:`~tracker_core.synth.raster.LensWarp`, floor points from each real pixel's undistorted
position, i.e. OpenCV's model): the floor is the plane
z = 0 inside |x|, |y| <= ``half_size_m``, the four walls stand at |x| or |y| = ``half_size_m``
and a ceiling closes the box at ``height_m``. Textures are procedural and seeded: a checker of
floor tiles with grout lines and value noise, walls with wallpaper stripes, a skirting board, a
rail and a few coloured posters, a plain ceiling; each surface is Lambert shaded once.

The shadow is computed once per frame on the floor (a top-down map): every foreground face lit
from above is projected onto z = 0 along the light direction and filled, the map is blurred
(soft penumbra), and each camera samples it at the floor point seen by each of its pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tracker_core.geometry.camera import Camera
from tracker_core.synth.config import SynthConfig
from tracker_core.synth.raster import LABEL_PROP, LensWarp, Mesh, face_normals

FLOOR, WALL, CEILING = 0, 1, 2
_NO_FLOOR = np.float32(1.0e7)  # floor coordinate of pixels that do not see the floor


@dataclass(frozen=True)
class Room:
    """The capture room; metres, world frame (z up, floor at z = 0). See :class:`SynthConfig` for each field."""

    half_size_m: float
    height_m: float
    floor_tile_m: float
    seed: int
    light_direction: tuple[float, float, float]
    ambient: float

    @classmethod
    def from_config(cls, config: SynthConfig) -> "Room":
        """The room a config describes (its defaults live in ``SynthConfig`` only)."""
        return cls(config.room_half_size_m, config.room_height_m, config.floor_tile_m, config.seed,
                   tuple(config.light_direction), config.ambient)


def _value_noise(x: np.ndarray, y: np.ndarray, *, cell_m: float, seed: int) -> np.ndarray:
    """Smooth value noise in [-1, 1] at world coordinates (N,) x, y; lattice spacing ``cell_m``."""
    table = np.random.default_rng([seed, 101]).uniform(-1.0, 1.0, size=(257, 257))
    gx, gy = x / cell_m, y / cell_m
    ix, iy = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
    fx, fy = gx - ix, gy - iy
    sx, sy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    ix, iy = ix % 256, iy % 256
    a, b = table[ix, iy], table[ix + 1, iy]
    c, d = table[ix, iy + 1], table[ix + 1, iy + 1]
    return (a + (b - a) * sx) * (1 - sy) + (c + (d - c) * sx) * sy


def _floor_albedo(x: np.ndarray, y: np.ndarray, room: Room) -> np.ndarray:
    tile = room.floor_tile_m
    checker = (np.floor(x / tile) + np.floor(y / tile)) % 2
    base = np.where(checker[:, None] > 0, [0.66, 0.60, 0.50], [0.46, 0.42, 0.36])
    gx, gy = np.abs((x / tile) - np.round(x / tile)), np.abs((y / tile) - np.round(y / tile))
    grout = (np.minimum(gx, gy) * tile) < 0.008
    base = np.where(grout[:, None], [0.30, 0.29, 0.27], base)
    noise = 0.6 * _value_noise(x, y, cell_m=0.07, seed=room.seed) + 0.4 * _value_noise(x, y, cell_m=0.5, seed=room.seed + 1)
    return base * (1.0 + 0.10 * noise[:, None])


def _wall_albedo(s: np.ndarray, z: np.ndarray, wall: np.ndarray, room: Room) -> np.ndarray:
    """Albedo at position ``s`` along the wall and height ``z``; ``wall`` in 0..3 (N,) ints."""
    hues = np.array([[0.80, 0.78, 0.70], [0.70, 0.76, 0.80], [0.80, 0.74, 0.74], [0.74, 0.80, 0.72]])
    base = hues[wall]
    stripes = (np.floor(s / 0.2) % 2)[:, None]
    base = base * (1.0 - 0.07 * stripes)
    base = np.where((z < 0.12)[:, None], [0.25, 0.22, 0.20], base)
    base = np.where((np.abs(z - 1.0) < 0.03)[:, None], [0.45, 0.40, 0.35], base)
    rng = np.random.default_rng([room.seed, 202])
    for w in range(4):
        for _ in range(3):  # posters: rectangles of saturated colour with a dark frame
            s0, z0 = rng.uniform(-room.half_size_m + 1, room.half_size_m - 2), rng.uniform(1.2, 2.2)
            ws, hz = rng.uniform(0.6, 1.4), rng.uniform(0.5, 1.0)
            colour = rng.uniform(0.1, 0.9, size=3)
            inner = (wall == w) & (s > s0) & (s < s0 + ws) & (z > z0) & (z < z0 + hz)
            frame = inner & ((s < s0 + 0.04) | (s > s0 + ws - 0.04) | (z < z0 + 0.04) | (z > z0 + hz - 0.04))
            base = np.where(inner[:, None], colour, base)
            base = np.where(frame[:, None], [0.1, 0.1, 0.1], base)
    noise = _value_noise(s + 37.0 * wall, z, cell_m=0.15, seed=room.seed + 2)
    return base * (1.0 + 0.06 * noise[:, None])


def intersect_room(origins: np.ndarray, directions: np.ndarray, room: Room) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each ray first hits the room.

    Parameters
    ----------
    origins, directions : ndarray of shape (N, 3), world metres; origins inside the room
    room : Room

    Returns
    -------
    surface : ndarray of shape (N,), int: FLOOR, WALL or CEILING
    hit : ndarray of shape (N, 3), world metres
    wall : ndarray of shape (N,), int: 0..3 for the walls at +x, +y, -x, -y (meaningful on walls)
    """
    o, d = np.asarray(origins, dtype=np.float64), np.asarray(directions, dtype=np.float64)
    h = room.half_size_m
    with np.errstate(divide="ignore", invalid="ignore"):
        t_z = np.where(d[:, 2] < 0, -o[:, 2] / d[:, 2], np.where(d[:, 2] > 0, (room.height_m - o[:, 2]) / d[:, 2], np.inf))
        t_x = np.where(d[:, 0] != 0, (np.sign(d[:, 0]) * h - o[:, 0]) / d[:, 0], np.inf)
        t_y = np.where(d[:, 1] != 0, (np.sign(d[:, 1]) * h - o[:, 1]) / d[:, 1], np.inf)
    t = np.minimum(t_z, np.minimum(t_x, t_y))
    hit = o + t[:, None] * d
    on_wall_x = (t_x <= t_y) & (t_x < t_z)
    on_wall_y = ~on_wall_x & (t_y < t_z)
    surface = np.where(on_wall_x | on_wall_y, WALL, np.where(d[:, 2] < 0, FLOOR, CEILING))
    wall = np.where(on_wall_x, np.where(d[:, 0] > 0, 0, 2), np.where(d[:, 1] > 0, 1, 3))
    return surface, hit, wall


def shade_room(surface: np.ndarray, hit: np.ndarray, wall: np.ndarray, room: Room) -> np.ndarray:
    """Lambert-shaded colour (N, 3) float64 [0, 1] of room points from :func:`intersect_room`."""
    f, w = surface == FLOOR, surface == WALL
    albedo = np.full((len(surface), 3), 0.85)
    albedo[f] = _floor_albedo(hit[f, 0], hit[f, 1], room)
    along = np.where(wall % 2 == 0, hit[:, 1], hit[:, 0])  # position along the wall
    albedo[w] = _wall_albedo(along[w], hit[w, 2], wall[w], room)
    inward = np.array([[-1.0, 0, 0], [0, -1.0, 0], [1.0, 0, 0], [0, 1.0, 0]])
    normal = np.where(f[:, None], [0.0, 0.0, 1.0], np.where(w[:, None], inward[wall], [0.0, 0.0, -1.0]))
    light = np.asarray(room.light_direction, dtype=np.float64)
    cosine = np.clip(-(normal @ (light / np.linalg.norm(light))), 0.0, 1.0)
    # walls and ceiling get extra ambient (bounce light) so that no surface is black
    shade = np.where(f, room.ambient + (1 - room.ambient) * cosine, 0.25 + 0.6 * room.ambient + 0.5 * cosine)
    return np.clip(albedo * shade[:, None], 0.0, 1.0)


@dataclass(frozen=True)
class Plate:
    """The empty room seen by one camera.

    Attributes
    ----------
    rgb : ndarray of shape (H, W, 3), float32, [0, 1]
        Noise-free background (anti-aliased by supersampling).
    floor_xy : ndarray of shape (H, W, 2), float32, metres
        World (x, y) of the floor point at each pixel centre; a huge value where the pixel does
        not see the floor.
    """

    rgb: np.ndarray
    floor_xy: np.ndarray


def _pinhole_rays(camera: Camera, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rays (origins (N, 3), directions (N, 3)) through pixels (N,) u, v of a pinhole camera."""
    K, R = camera.K, camera.rotation
    y = (v - K[1, 2]) / K[1, 1]
    x = (u - K[0, 2] - K[0, 1] * y) / K[0, 0]
    d_world = x[:, None] * R[0] + y[:, None] * R[1] + R[2]  # R^T (x, y, 1), without a BLAS call
    return np.broadcast_to(camera.centre_in_world, d_world.shape), d_world


def render_plate(warp: LensWarp, room: Room, *, supersampling: int) -> Plate:
    """Ray-cast the room for every pixel of ``warp.camera``.

    Colour is ray-cast on the pinhole canvas with ``supersampling``^2 samples per pixel and then
    warped into the (distorted) image; the floor points are cast exactly from each real pixel
    centre (its undistorted position on the canvas).
    """
    pin, n = warp.pinhole, int(supersampling)
    uu, vv = np.meshgrid(np.arange(pin.width, dtype=np.float64), np.arange(pin.height, dtype=np.float64))
    acc = np.zeros((uu.size, 3))
    for k in range(n * n):
        du, dv = ((k % n) + 0.5) / n - 0.5, ((k // n) + 0.5) / n - 0.5
        acc += shade_room(*intersect_room(*_pinhole_rays(pin, uu.ravel() + du, vv.ravel() + dv), room), room)
    rgb = warp.warp((acc / (n * n)).reshape(pin.height, pin.width, 3).astype(np.float32))
    if warp.map_x is not None:
        uu, vv = warp.map_x.astype(np.float64), warp.map_y.astype(np.float64)
    surface, hit, _ = intersect_room(*_pinhole_rays(pin, uu.ravel(), vv.ravel()), room)
    floor_xy = np.where((surface == FLOOR)[:, None], hit[:, :2], _NO_FLOOR).astype(np.float32)
    h, w = warp.camera.height, warp.camera.width
    return Plate(rgb, floor_xy.reshape(h, w, 2))


@dataclass(frozen=True)
class ShadowMap:
    """Soft shadow on the floor, top-down: ``darkness[i, j]`` at x = x0 + j res, y = y0 + i res.

    Attributes
    ----------
    darkness : ndarray of shape (h, w), float32, [0, 1] (1 = full shadow)
    origin_xy : (x0, y0), metres, world
    resolution_m : float, metres per map pixel
    """

    darkness: np.ndarray
    origin_xy: tuple[float, float]
    resolution_m: float

    def sample(self, floor_xy: np.ndarray) -> np.ndarray:
        """Darkness (H, W) float32 at the floor points (H, W, 2) of a plate (0 off the floor)."""
        mx = (floor_xy[..., 0] - self.origin_xy[0]) / self.resolution_m
        my = (floor_xy[..., 1] - self.origin_xy[1]) / self.resolution_m
        return cv2.remap(self.darkness, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)


def shadow_map(
    vertices_in_world: np.ndarray,
    faces: np.ndarray,
    light_direction: np.ndarray,
    *,
    softness_m: float,
    resolution_m: float = 0.015,
) -> ShadowMap:
    """The floor shadow of a mesh (V, 3) / (F, 3) under a directional light travelling along ``light_direction``."""
    d = np.asarray(light_direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    v = np.asarray(vertices_in_world, dtype=np.float64)
    t = np.maximum(v[:, 2], 0.0) / -d[2]
    floor = v[:, :2] + t[:, None] * d[:2]
    lit = face_normals(v, faces) @ d < 0.0
    margin = 3.0 * softness_m + 2.0 * resolution_m
    if not np.any(lit):
        return ShadowMap(np.zeros((1, 1), np.float32), (0.0, 0.0), resolution_m)
    used = floor[np.unique(faces[lit])]
    x0, y0 = used.min(axis=0) - margin
    size = np.ceil((used.max(axis=0) + margin - (x0, y0)) / resolution_m).astype(int) + 1
    darkness = np.zeros((size[1], size[0]), np.float32)
    fixed = np.round((floor - (x0, y0)) / resolution_m * 16.0).astype(np.int32)[faces[lit]]
    for poly in fixed:
        cv2.fillConvexPoly(darkness, poly, 1.0, cv2.LINE_8, 4)
    sigma = softness_m / resolution_m
    darkness = cv2.GaussianBlur(darkness, (0, 0), sigmaX=sigma, sigmaY=sigma)
    return ShadowMap(darkness, (float(x0), float(y0)), resolution_m)


def box_mesh(centre: np.ndarray, half_extents: np.ndarray, world_from_box: np.ndarray, *, cell_m: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """A closed box (vertices (V, 3), faces (F, 3), outward CCW) split into cells of about ``cell_m``.

    ``centre`` and ``half_extents`` (3,) are in the box frame, mapped to the world by ``world_from_box`` (4, 4).
    """
    verts, faces = [], []
    c, e = np.asarray(centre, float), np.asarray(half_extents, float)
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, w = (axis + 1) % 3, (axis + 2) % 3  # (u, w, axis) right-handed
            nu, nw = (max(1, int(np.ceil(2 * e[i] / cell_m))) for i in (u, w))
            su, sw = np.meshgrid(np.linspace(-1, 1, nu + 1), np.linspace(-1, 1, nw + 1), indexing="ij")
            p = np.zeros(su.shape + (3,))
            p[..., axis], p[..., u], p[..., w] = sign, su, sw
            base = sum(len(x) for x in verts)
            verts.append((c + p * e).reshape(-1, 3))
            idx = base + np.arange((nu + 1) * (nw + 1)).reshape(nu + 1, nw + 1)
            a, b, cc, dd = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
            quad = np.stack([a, b, cc, dd], -1).reshape(-1, 4)
            if sign < 0:
                quad = quad[:, ::-1]
            faces.append(np.concatenate([quad[:, [0, 1, 2]], quad[:, [0, 2, 3]]]))
    v = np.concatenate(verts)
    m = np.asarray(world_from_box, dtype=np.float64)
    return v @ m[:3, :3].T + m[:3, 3], np.concatenate(faces).astype(np.int64)


def chair_mesh(position: tuple[float, float, float], yaw: float, seat_height: float, *,
               seat_depth: float = 0.46, seat_width: float = 0.46) -> Mesh:
    """A wooden chair: seat, four legs and a back with two posts and a rail.

    Chair frame: origin on the floor below the seat centre, x forward (the way a sitter faces),
    y left, z up; ``yaw`` (radians) turns it about the world z axis; ``position`` (3,) metres,
    world; ``seat_height`` is the top of the seat above the floor, metres; the seat measures
    ``seat_depth`` (x) by ``seat_width`` (y), metres. The back stands on the seat's rear edge.
    """
    c, s = np.cos(yaw), np.sin(yaw)
    world_from_chair = np.eye(4)
    world_from_chair[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    world_from_chair[:3, 3] = position
    hx, hy, thick, leg, back_h = seat_depth / 2, seat_width / 2, 0.025, 0.02, 0.45
    seat_colour, leg_colour = (0.55, 0.36, 0.20), (0.42, 0.27, 0.15)
    parts = [((0, 0, seat_height - thick), (hx, hy, thick), seat_colour)]
    for x in (-1, 1):
        for y in (-1, 1):
            parts.append(((x * (hx - leg), y * (hy - leg), (seat_height - 2 * thick) / 2),
                          (leg, leg, (seat_height - 2 * thick) / 2), leg_colour))
    for y in (-1, 1):
        parts.append(((-hx + leg, y * (hy - leg), seat_height + back_h / 2), (leg, leg, back_h / 2), leg_colour))
    parts.append(((-hx + leg, 0, seat_height + back_h - 0.09), (leg * 0.8, hy, 0.08), seat_colour))
    verts, faces, albedo, n = [], [], [], 0
    for centre, ext, colour in parts:
        v, f = box_mesh(np.array(centre, float), np.array(ext, float), world_from_chair)
        verts.append(v)
        faces.append(f + n)
        albedo.append(np.tile(colour, (len(f), 1)))
        n += len(v)
    f = np.concatenate(faces)
    return Mesh(np.concatenate(verts), f, np.concatenate(albedo), np.full(len(f), LABEL_PROP))
