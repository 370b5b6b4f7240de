"""EasyMocap's ``intri.yml`` + ``extri.yml`` (OpenCV FileStorage YAML): reader.

Layout (EasyMocap's ``write_intri`` / ``write_extri``)::

    intri.yml                          extri.yml
      names: ["01", "02", ...]           names: ["01", "02", ...]
      K_01: !!opencv-matrix 3x3 px       R_01: !!opencv-matrix 3x1   Rodrigues, world -> camera
      dist_01: !!opencv-matrix 1x5       Rot_01: !!opencv-matrix 3x3 the same rotation as a matrix
      H_01: 1080   W_01: 1920 (optional) T_01: !!opencv-matrix 3x1   world -> camera, metres

``R_<name>`` is used when present (as EasyMocap's own ``read_camera`` does), else ``Rot_``.
EasyMocap does not always store the image size: it then comes from ``image_sizes`` or is
estimated from the principal point. Translations are returned as stored (EasyMocap documents
metres; ``load_calibration`` still applies its unit check).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from tracker_core.calibration import _fields as f
from tracker_core.calibration.opencv_storage import node_strings, node_value, open_storage
from tracker_core.errors import CalibrationError
from tracker_core.geometry.rig import CameraRig

INTRI = "intri.yml"
EXTRI = "extri.yml"


def _stored_size(fs, name: str, source: Path) -> tuple[int, int] | None:
    h, w = node_value(fs, f"H_{name}", source), node_value(fs, f"W_{name}", source)
    if h is None and w is None:
        return None
    if h is None or w is None:
        missing = f"H_{name}" if h is None else f"W_{name}"
        raise CalibrationError(source, missing, "missing", f"H_{name} and W_{name} together")
    return f.image_size([w, h], source, f"W_{name}/H_{name}")


def read_easymocap(
    intri_path: str | Path,
    extri_path: str | Path | None = None,
    *,
    image_sizes: Mapping[str, tuple[int, int]] | None = None,
) -> CameraRig:
    """Read an EasyMocap calibration; ``extri_path`` defaults to ``extri.yml`` next to ``intri_path``.

    Returns the cameras in the order of intri.yml's ``names``, translation in the file's units.
    """
    intri_path = Path(intri_path)
    extri_path = intri_path.with_name(EXTRI) if extri_path is None else Path(extri_path)
    if not extri_path.is_file():
        raise CalibrationError(extri_path, None, "file not found", f"{EXTRI} next to {intri_path.name}")
    intri, extri = open_storage(intri_path), open_storage(extri_path)
    try:
        names = node_strings(intri, "names", intri_path)
        if not names:
            raise CalibrationError(intri_path, "names", "missing or empty", "the list of camera names")
        f.check_unique(names, intri_path, "names")
        extri_names = node_strings(extri, "names", extri_path)
        if extri_names is not None and set(names) - set(extri_names):
            raise CalibrationError(
                extri_path, "names", f"lacks {sorted(set(names) - set(extri_names))}", f"every camera of {intri_path.name}"
            )
        cams = []
        for name in names:
            K_key, d_key, r_key, t_key = f"K_{name}", f"dist_{name}", f"R_{name}", f"T_{name}"
            K = node_value(intri, K_key, intri_path)
            if K is None:
                raise CalibrationError(intri_path, K_key, "missing", f"a 3x3 camera matrix for camera {name!r}")
            K = f.intrinsic_matrix(K, intri_path, K_key)
            dist = node_value(intri, d_key, intri_path)
            if dist is None:
                raise CalibrationError(intri_path, d_key, "missing", f"1x5 distortion coefficients for camera {name!r}")
            dist = f.distortion(dist, intri_path, d_key, fisheye=False)
            rot = node_value(extri, r_key, extri_path)
            if rot is None:
                r_key = f"Rot_{name}"
                rot = node_value(extri, r_key, extri_path)
            if rot is None:
                raise CalibrationError(extri_path, f"R_{name}", "missing", f"R_{name} (3x1) or Rot_{name} (3x3)")
            R = f.rotation(rot, extri_path, r_key)
            t = node_value(extri, t_key, extri_path)
            if t is None:
                raise CalibrationError(extri_path, t_key, "missing", f"a 3x1 translation for camera {name!r}")
            t = f.vector3(t, extri_path, t_key)
            size = f.resolve_size(name, _stored_size(intri, name, intri_path), image_sizes, K, intri_path)
            cams.append(f.make_camera(name, size, K, dist, R, t, fisheye=False, source=intri_path, field=K_key))
    finally:
        intri.release()
        extri.release()
    return CameraRig(tuple(cams))
