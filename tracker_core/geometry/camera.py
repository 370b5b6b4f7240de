"""A calibrated camera: OpenCV's pinhole model with its distortion (or its fisheye model).

Frames: the camera frame is OpenCV's (x right, y down, z forward, metres); the world frame is
metres with Z up. The pose is stored once, as ``camera_from_world`` (4, 4); everything else
is derived. Pixels are (u, v) = (column, row) with the origin at the centre of the top-left
pixel, which is OpenCV's convention, so ``K`` is used unchanged.

The forward map (``project``), its inverse (``backproject`` / ``undistort_pixels``) and
``pixels_at_depth`` sit side by side; projection goes through OpenCV itself so that the
distortion model is exactly OpenCV's.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from tracker_core.geometry.rotation import invert_transform, matrix_from_rotvec, rotvec_from_matrix, transform_from

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)


def _as_points(points: np.ndarray, width: int, name: str) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1 and p.shape[0] == width:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != width:
        raise ValueError(f"{name}: shape {p.shape}, expected (N, {width})")
    return p


def _upper_affine_t(M: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(2, N) first two rows of ``M @ [a; b; 1]`` for a (3, 3) ``M`` (an intrinsic matrix or
    its inverse): ``a M00 + b M01 + M02`` and ``b M11 + a M10 + M12``, in that order of
    operations, skipping zero off-diagonal terms."""
    out = np.empty((2, a.shape[0]))
    x, y = out[0], out[1]
    np.multiply(a, M[0, 0], out=x)
    if M[0, 1] != 0.0:
        x += b * M[0, 1]
    x += M[0, 2]
    np.multiply(b, M[1, 1], out=y)
    if M[1, 0] != 0.0:
        y += a * M[1, 0]
    y += M[1, 2]
    return out


@dataclass(frozen=True, eq=False)
class Camera:
    """One calibrated camera.

    Parameters
    ----------
    name : str
        Camera name, as in the recording's videos/ folder (``"cam01"``).
    width, height : int
        Image size in pixels.
    K : ndarray of shape (3, 3), float64, pixels
        Intrinsic matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``.
    dist : ndarray of shape (n,), float64
        OpenCV distortion coefficients (k1, k2, p1, p2[, k3[, k4, k5, k6]]); for
        ``fisheye=True`` the four fisheye coefficients (k1, k2, k3, k4).
    camera_from_world : ndarray of shape (4, 4), float64, metres
        Rigid transform taking world points into the camera frame.
    fisheye : bool
        Use OpenCV's fisheye (equidistant) model instead of the pinhole + Brown model.
    """

    name: str
    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray
    camera_from_world: np.ndarray
    fisheye: bool = False
    _rvec: np.ndarray = field(init=False, repr=False)
    _has_distortion: bool = field(init=False, repr=False)
    _K_inv: np.ndarray = field(init=False, repr=False)
    _R: np.ndarray = field(init=False, repr=False)
    _t: np.ndarray = field(init=False, repr=False)
    _centre: np.ndarray = field(init=False, repr=False)
    _pinhole: bool = field(init=False, repr=False)
    _P: np.ndarray = field(init=False, repr=False)
    _A: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        K = np.array(self.K, dtype=np.float64)
        dist = np.array(self.dist, dtype=np.float64).reshape(-1)
        pose = np.array(self.camera_from_world, dtype=np.float64)
        if K.shape != (3, 3):
            raise ValueError(f"camera {self.name!r}: K has shape {K.shape}, expected (3, 3)")
        if pose.shape != (4, 4):
            raise ValueError(f"camera {self.name!r}: camera_from_world has shape {pose.shape}, expected (4, 4)")
        if self.fisheye and dist.size not in (0, 4):
            raise ValueError(f"camera {self.name!r}: fisheye dist has {dist.size} values, expected 4")
        if not self.fisheye and dist.size not in (0, 4, 5, 8, 12, 14):
            raise ValueError(f"camera {self.name!r}: dist has {dist.size} values, expected 4, 5, 8, 12 or 14")
        for label, arr in (("K", K), ("dist", dist), ("camera_from_world", pose)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"camera {self.name!r}: {label} contains NaN or inf")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ValueError(f"camera {self.name!r}: size {self.width}x{self.height}, expected positive")
        if self.fisheye and dist.size == 0:
            dist = np.zeros(4)
        for arr in (K, dist, pose):
            arr.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "camera_from_world", pose)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "_rvec", rotvec_from_matrix(pose[:3, :3]))
        # Cached: K and dist are frozen (read-only arrays of a frozen dataclass).
        object.__setattr__(self, "_has_distortion", bool(np.any(dist != 0.0)))
        K_inv = np.linalg.inv(K)
        K_inv.setflags(write=False)
        object.__setattr__(self, "_K_inv", K_inv)
        # Per-camera constants of the hot paths (contiguous copies, read-only).
        R = np.ascontiguousarray(pose[:3, :3])
        t = np.ascontiguousarray(pose[:3, 3])
        centre = -R.T @ t
        for arr in (R, t, centre):
            arr.setflags(write=False)
        object.__setattr__(self, "_R", R)
        object.__setattr__(self, "_t", t)
        object.__setattr__(self, "_centre", centre)
        object.__setattr__(self, "_pinhole", not self._has_distortion and not self.fisheye)
        # Pinhole shortcuts: [u z, v z, z] = P [X; 1] and X = z A [u; v; 1] + centre.
        P = K @ pose[:3]
        A = R.T @ K_inv
        for arr in (P, A):
            arr.setflags(write=False)
        object.__setattr__(self, "_P", P)
        object.__setattr__(self, "_A", A)

    # ----- named constructors -------------------------------------------------------------
    @classmethod
    def from_rvec_tvec(
        cls,
        name: str,
        width: int,
        height: int,
        K: np.ndarray,
        dist: np.ndarray,
        rvec: np.ndarray,
        tvec: np.ndarray,
        *,
        fisheye: bool = False,
    ) -> "Camera":
        """From OpenCV's extrinsics: Rodrigues ``rvec`` (3,) and ``tvec`` (3,) metres, world -> camera."""
        rvec = np.asarray(rvec, dtype=np.float64).reshape(3)
        tvec = np.asarray(tvec, dtype=np.float64).reshape(3)
        pose = transform_from(matrix_from_rotvec(rvec), tvec)
        return cls(name, width, height, K, dist, pose, fisheye)

    @classmethod
    def look_at(
        cls,
        name: str,
        width: int,
        height: int,
        *,
        centre_in_world: np.ndarray,
        target_in_world: np.ndarray,
        focal_px: float,
        up_in_world: np.ndarray = (0.0, 0.0, 1.0),
        dist: np.ndarray = (),
    ) -> "Camera":
        """A camera at ``centre_in_world`` looking at ``target_in_world`` (metres), image up = world up."""
        c = np.asarray(centre_in_world, dtype=np.float64)
        z = np.asarray(target_in_world, dtype=np.float64) - c
        z /= np.linalg.norm(z)
        x = np.cross(z, np.asarray(up_in_world, dtype=np.float64))
        if np.linalg.norm(x) < 1e-9:
            raise ValueError(f"camera {name!r}: viewing direction is parallel to up")
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        world_from_camera = transform_from(np.stack([x, y, z], axis=1), c)
        K = np.array([[focal_px, 0, (width - 1) / 2], [0, focal_px, (height - 1) / 2], [0, 0, 1]])
        return cls(name, width, height, K, np.asarray(dist, dtype=np.float64), invert_transform(world_from_camera))

    def with_pose(self, camera_from_world: np.ndarray) -> "Camera":
        """A copy with another pose."""
        return replace(self, camera_from_world=camera_from_world)

    def scaled(self, factor: float) -> "Camera":
        """The same camera for an image resized by ``factor`` (pixel-centre convention kept)."""
        w, h = round(self.width * factor), round(self.height * factor)
        sx, sy = w / self.width, h / self.height
        K = self.K.copy()
        K[0, 0] *= sx
        K[0, 1] *= sx
        K[1, 1] *= sy
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        return replace(self, width=w, height=h, K=K)

    # ----- derived quantities ---------------------------------------------------------------
    @property
    def world_from_camera(self) -> np.ndarray:
        """(4, 4) transform taking camera-frame points to the world."""
        return invert_transform(self.camera_from_world)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation of ``camera_from_world``."""
        return self.camera_from_world[:3, :3]

    @property
    def translation(self) -> np.ndarray:
        """(3,) translation of ``camera_from_world``, metres (OpenCV's tvec)."""
        return self.camera_from_world[:3, 3]

    @property
    def rvec(self) -> np.ndarray:
        """(3,) Rodrigues vector of ``camera_from_world`` (OpenCV's rvec), radians."""
        return self._rvec.copy()

    @property
    def centre_in_world(self) -> np.ndarray:
        """(3,) optical centre in world metres: ``-R^T t``."""
        return self._centre.copy()

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return (self.width, self.height)

    @property
    def has_distortion(self) -> bool:
        return self._has_distortion

    # ----- forward map -----------------------------------------------------------------------
    def world_to_camera(self, points_in_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 3) camera-frame points, metres."""
        p = _as_points(points_in_world, 3, "points_in_world")
        return p @ self.rotation.T + self.translation

    def project(self, points_in_world: np.ndarray) -> np.ndarray:
        """Project (N, 3) world points (metres) to (N, 2) distorted pixels.

        Points behind the camera get meaningless pixels: use ``project_with_depth`` to mask them.
        """
        return self.project_with_depth(points_in_world)[0]

    def project_with_depth(self, points_in_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project (N, 3) world points; returns ((N, 2) pixels, (N,) depth z_camera in metres)."""
        p = _as_points(points_in_world, 3, "points_in_world")
        if p.shape[0] == 0:
            return np.zeros((0, 2)), p @ self._R[2] + self._t[2]
        if self._pinhole:
            uv_t, _ = self.project_points_t(p.T)
            return np.ascontiguousarray(uv_t.T), p @ self._R[2] + self._t[2]
        depth = p @ self.rotation[2] + self.translation[2]
        if self.fisheye:
            uv, _ = cv2.fisheye.projectPoints(p.reshape(-1, 1, 3), self._rvec, self.translation, self.K, self.dist)
        else:
            uv, _ = cv2.projectPoints(p.reshape(-1, 1, 3), self._rvec, self.translation, self.K, self.dist)
        return uv.reshape(-1, 2), depth

    def camera_points_t(self, points_in_world_t: np.ndarray) -> np.ndarray:
        """(3, N) world points (metres, one point per column) -> (3, N) camera-frame points."""
        return self._R @ points_in_world_t + self._t[:, None]

    def project_points_t(self, points_in_world_t: np.ndarray,
                         points_in_camera_t: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`project_with_depth` of points stored one per column.

        Parameters
        ----------
        points_in_world_t : ndarray of shape (3, N), float64, metres
        points_in_camera_t : ndarray of shape (3, N), optional
            ``camera_points_t(points_in_world_t)`` when the caller has it already.

        Returns
        -------
        pixels_t : ndarray of shape (2, N), float64, px
            Rows u and v (distortion included).
        depth : ndarray of shape (N,), float64, metres
            z in the camera frame.
        """
        pc = self.camera_points_t(points_in_world_t) if points_in_camera_t is None else points_in_camera_t
        depth = pc[2]
        n = depth.shape[0]
        if not self._pinhole:
            p = np.ascontiguousarray(np.asarray(points_in_world_t, dtype=np.float64).T)
            if n == 0:
                return np.zeros((2, 0)), depth
            if self.fisheye:
                uv, _ = cv2.fisheye.projectPoints(p.reshape(-1, 1, 3), self._rvec, self.translation, self.K, self.dist)
            else:
                uv, _ = cv2.projectPoints(p.reshape(-1, 1, 3), self._rvec, self.translation, self.K, self.dist)
            return np.ascontiguousarray(uv.reshape(-1, 2).T), depth
        z = np.where(np.abs(depth) < 1e-12, 1e-12, depth)
        return _upper_affine_t(self.K, pc[0] / z, pc[1] / z), depth

    def project_h(self, points_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project homogeneous world points stored one per column.

        Parameters
        ----------
        points_h : ndarray of shape (4, N), float64
            Rows x, y, z (metres, world) and 1.

        Returns
        -------
        pixels_t : ndarray of shape (2, N), float64, px (distortion included)
        depth : ndarray of shape (N,), float64, metres, camera-frame z

        The pixels of :meth:`project_with_depth` up to float rounding: without distortion
        they are ``[u z, v z, z] = K [R | t] [X; 1]`` divided through, one matrix product.
        """
        if not self._pinhole:
            return self.project_points_t(points_h[:3])
        h = self._P @ points_h
        depth = h[2]
        z = np.where(np.abs(depth) < 1e-12, 1e-12, depth)
        return np.divide(h[:2], z, out=h[:2]), depth

    def steps_at_depth_t(self, steps_t: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """World displacement of pixel steps at camera-frame depths (pinhole cameras only).

        ``pixels_at_depth(p + s, z) - pixels_at_depth(p, z)``, which for an undistorted
        camera is ``z A [s; 0]`` with ``A = R^T K^-1``, whatever ``p``.

        Parameters
        ----------
        steps_t : ndarray of shape (2, N), px (rows du, dv)
        depth : ndarray of shape (N,), metres

        Returns
        -------
        ndarray of shape (3, N), metres, world
        """
        if not self._pinhole:
            raise ValueError(f"camera {self.name!r}: steps_at_depth_t needs a camera without distortion")
        out = self._A[:, :2] @ steps_t
        out *= depth
        return out

    # ----- inverse map -----------------------------------------------------------------------
    def normalised_from_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """(N, 2) distorted pixels -> (N, 2) ideal normalised coordinates (x/z, y/z)."""
        uv = _as_points(pixels, 2, "pixels")
        if uv.shape[0] == 0:
            return np.zeros((0, 2))
        if self.fisheye:
            return cv2.fisheye.undistortPoints(uv.reshape(-1, 1, 2), self.K, self.dist).reshape(-1, 2)
        if not self.has_distortion:
            return np.ascontiguousarray(self._normalised_t(uv[:, 0], uv[:, 1]).T)
        return cv2.undistortPoints(
            uv.reshape(-1, 1, 2), self.K, self.dist, R=None, P=None, criteria=_UNDISTORT_CRITERIA
        ).reshape(-1, 2)

    def undistort_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """(N, 2) distorted pixels -> (N, 2) pixels of the ideal pinhole camera with the same K."""
        xy = self.normalised_from_pixels(pixels)
        return xy @ self.K[:2, :2].T + self.K[:2, 2]

    def backproject(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rays through (N, 2) pixels: ((N, 3) origins, (N, 3) unit directions), world frame."""
        xy = self.normalised_from_pixels(pixels)
        d_cam = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
        d_world = d_cam @ self.rotation  # R^T d, row-wise
        d_world /= np.linalg.norm(d_world, axis=1, keepdims=True)
        origins = np.broadcast_to(self.centre_in_world, d_world.shape).copy()
        return origins, d_world

    def pixels_at_depth(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """World points (N, 3) seen at (N, 2) pixels with camera-frame depth z (N,) metres."""
        if self._pinhole:
            uv = _as_points(pixels, 2, "pixels")
            z = np.broadcast_to(np.asarray(depth, dtype=np.float64), (uv.shape[0],))
            return np.ascontiguousarray(self.pixels_at_depth_t(uv.T, z).T)
        xy = self.normalised_from_pixels(pixels)
        z = np.broadcast_to(np.asarray(depth, dtype=np.float64), (xy.shape[0],))
        p_cam = np.concatenate([xy * z[:, None], z[:, None]], axis=1)
        return (p_cam - self.translation) @ self.rotation

    def pixels_at_depth_t(self, pixels_t: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """:meth:`pixels_at_depth` of points stored one per column.

        Parameters
        ----------
        pixels_t : ndarray of shape (2, N), px (rows u, v)
        depth : ndarray of shape (N,), metres, camera-frame z

        Returns
        -------
        ndarray of shape (3, N), float64, metres, world (one point per column)
        """
        z = np.asarray(depth, dtype=np.float64)
        if self._pinhole:
            xy = self._normalised_t(pixels_t[0], pixels_t[1])
        else:
            xy = np.ascontiguousarray(self.normalised_from_pixels(np.asarray(pixels_t).T).T)
        p = np.empty((3, z.shape[0]))
        t = self._t
        np.multiply(xy[0], z, out=p[0])
        np.multiply(xy[1], z, out=p[1])
        p[0] -= t[0]
        p[1] -= t[1]
        np.subtract(z, t[2], out=p[2])
        return self._R.T @ p

    def _normalised_t(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(2, N) ideal normalised coordinates of undistorted pixels ``u``, ``v`` (pinhole)."""
        return _upper_affine_t(self._K_inv, u, v)

    def undistort_image(self, image: np.ndarray) -> np.ndarray:
        """The image as the ideal pinhole camera with the same K would see it."""
        if not self.has_distortion:
            return image.copy()
        if self.fisheye:
            m1, m2 = cv2.fisheye.initUndistortRectifyMap(
                self.K, self.dist, np.eye(3), self.K, self.size, cv2.CV_32FC1
            )
            return cv2.remap(image, m1, m2, cv2.INTER_LINEAR)
        return cv2.undistort(image, self.K, self.dist)

    def __repr__(self) -> str:
        c = self.centre_in_world
        return (
            f"Camera({self.name!r}, {self.width}x{self.height}, f=({self.fx:.1f}, {self.fy:.1f}) px, "
            f"centre=({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}) m{', fisheye' if self.fisheye else ''})"
        )
