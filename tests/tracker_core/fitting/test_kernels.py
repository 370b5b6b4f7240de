"""The compiled contour search and forces (tracker_core.fitting.kernels).

Two kinds of check: a hand-built cube, whose occluding contour seen from a known camera is
known by construction (six of its twelve edges), projected with OpenCV; and the compiled
path against the numpy one (same arrays bit for bit) on the body mesh, one and two persons,
and on field samples at and beyond the image border.
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest

import tracker_core.fitting.forces as forces_mod
import tracker_core.fitting.model_contour as mc
from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import forward_kinematics
from tracker_core.body.mesh import BodyMesh
from tracker_core.field.distance_field import DistanceField
from tracker_core.fitting import project_model_contour
from tracker_core.fitting import kernels
from tracker_core.fitting.forces import MIN_GRADIENT, contour_forces
from tracker_core.fitting.model_contour import MeshTopology, PosedMesh
from tracker_core.geometry import Camera

CAM = Camera.look_at("cube", 320, 240, centre_in_world=(4.0, 3.0, 2.5),
                     target_in_world=(0.0, 0.0, 0.0), focal_px=300.0)


def cube_mesh(half: float, centre=(0.0, 0.0, 0.0)) -> BodyMesh:
    """The cube ``centre + [-half, half]^3``: 8 vertices, 12 outward triangles, one link."""
    c = np.asarray(centre, dtype=np.float64)
    v = np.array(list(itertools.product((-1.0, 1.0), repeat=3))) * half + c   # index 4x+2y+z
    quads = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            ids = [i for i in range(8) if (v[i, axis] - c[axis]) * sign > 0]
            # order the face's four corners counter-clockwise seen from outside
            n = np.zeros(3)
            n[axis] = sign
            p = v[ids] - v[ids].mean(axis=0)
            e1 = p[0] / np.linalg.norm(p[0])
            e2 = np.cross(n, e1)
            ids = [ids[k] for k in np.argsort(np.arctan2(p @ e2, p @ e1))]
            quads.append(ids)
    faces = np.array([t for q in quads for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))], dtype=np.int64)
    owners: dict = {}
    for f, tri in enumerate(faces):
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            owners.setdefault((min(a, b), max(a, b)), []).append(f)
    edges = np.array(sorted(owners), dtype=np.int64)
    edge_faces = np.array([owners[tuple(e)] for e in edges], dtype=np.int64)
    assert edge_faces.shape == (18, 2)
    normals = (v - c) / np.linalg.norm(v - c, axis=1, keepdims=True)
    zeros = np.zeros(8, dtype=np.intp)
    return BodyMesh(v, zeros, zeros.copy(), faces, np.zeros(12, dtype=np.intp), normals, edges, edge_faces)


def posed_cube(mesh: BodyMesh) -> PosedMesh:
    topo = MeshTopology.from_mesh(mesh)
    return PosedMesh(topo, mesh.vertices_in_link, topo.face_normals_in_link)


@pytest.fixture(params=["compiled", "numpy"])
def path(request, monkeypatch):
    if request.param == "numpy":
        monkeypatch.setattr(mc, "_kernels", None)
        monkeypatch.setattr(forces_mod, "_kernels", None)
    return request.param


def projected(points: np.ndarray) -> np.ndarray:
    uv, _ = cv2.projectPoints(np.asarray(points, np.float64).reshape(-1, 1, 3), CAM.rvec,
                              CAM.translation, CAM.K, np.zeros(5))
    return uv.reshape(-1, 2)


def silhouette_edges(half: float, centre) -> list[tuple[np.ndarray, np.ndarray]]:
    """The six contour edges of the cube seen from ``CAM`` (in the +x, +y, +z octant of
    every cube used here): its front faces are x = +, y = +, z = +, and the contour is the
    edges of those faces that border a back face."""
    c = np.asarray(centre, dtype=np.float64)
    out = []
    for front in range(3):                   # edges of the face x_front = +half ...
        for other in range(3):               # ... on the back face x_other = -half
            if other == front:
                continue
            free = 3 - front - other         # the edge runs along this axis
            a, b = np.zeros(3), np.zeros(3)
            a[front] = b[front] = half
            a[other] = b[other] = -half
            a[free], b[free] = -half, half
            out.append((a + c, b + c))
    return out


def test_camera_sees_the_cube_from_the_positive_octant():
    assert np.all(CAM.centre_in_world > 1.0)
    assert CAM._pinhole


def test_cube_contour_is_its_six_silhouette_edges(path):
    half = 0.5
    c = project_model_contour(CAM, [posed_cube(cube_mesh(half))], sample_spacing_px=2.0)
    edges = silhouette_edges(half, (0, 0, 0))
    assert len(edges) == 6
    # every sample on exactly one silhouette edge, at the expected fractions
    expected = []
    for a, b in edges:
        ua, ub = projected([a, b])
        n = max(1, int(np.ceil(np.linalg.norm(ub - ua) / 2.0)))
        expected.append((a, b, n))
    assert len(c) == sum(n for _, _, n in expected)   # a lone convex body: all visible
    centre_px = projected([[0.0, 0.0, 0.0]])[0]
    seen = np.zeros(len(c), dtype=int)
    for a, b, n in expected:
        t = (np.arange(n) + 0.5) / n
        pts = a + t[:, None] * (b - a)
        d = np.linalg.norm(c.points_in_world[:, None, :] - pts[None], axis=2)
        hit = d.min(axis=1) < 1e-12
        assert hit.sum() == n
        seen += hit
        # pixels and depths by OpenCV, normals perpendicular to the edge and outwards
        np.testing.assert_allclose(c.pixels[hit], projected(c.points_in_world[hit]), atol=1e-9)
        ua, ub = projected([a, b])
        along = (ub - ua) / np.linalg.norm(ub - ua)
        nrm = c.normal_2d[hit]
        np.testing.assert_allclose(nrm @ along, 0.0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-12)
        assert np.all((c.pixels[hit] - centre_px) @ nrm[0] > 0)
        # the reported face is the front one of the edge, with link and person 0
        faces = cube_mesh(half).faces[c.face[hit]]
        normals = MeshTopology.from_mesh(cube_mesh(half)).face_normals_in_link[c.face[hit]]
        assert np.all(np.einsum("ij,ij->i", normals, CAM.centre_in_world - c.points_in_world[hit]) > 0)
        assert faces.shape == (n, 3)
    assert np.all(seen == 1)
    assert np.all(c.link == 0) and np.all(c.person == 0)
    np.testing.assert_allclose(c.depth, CAM.project_with_depth(c.points_in_world)[1], rtol=1e-12)
    # the mask: pixel centres well inside / outside the projected hexagon
    hull = cv2.convexHull(projected(cube_mesh(half).vertices_in_link).astype(np.float32))
    ys, xs = np.mgrid[0:CAM.height, 0:CAM.width]
    sd = np.array([cv2.pointPolygonTest(hull, (float(x), float(y)), True)
                   for x, y in zip(xs.ravel()[::7], ys.ravel()[::7])])
    m = c.mask.ravel()[::7]
    assert np.all(m[sd > 1.0]) and not np.any(m[sd < -1.0])


def test_cube_hidden_behind_another_loses_the_covered_samples(path):
    """Two persons: a small cube behind (and partly covered by) a big one. The far cube's
    samples whose probe pixel is inside the near cube's outline are dropped."""
    near, far = cube_mesh(0.5), cube_mesh(0.3, centre=(-1.0, -0.3, 0.2))
    c = project_model_contour(CAM, [posed_cube(near), posed_cube(far)], sample_spacing_px=1.0,
                              visibility_offset_px=2.0)
    hull = cv2.convexHull(projected(near.vertices_in_link).astype(np.float32))
    own = silhouette_edges(0.3, (-1.0, -0.3, 0.2))
    checked = dropped = 0
    for a, b in own:
        ua, ub = projected([a, b])
        n = max(1, int(np.ceil(np.linalg.norm(ub - ua) / 1.0)))
        t = (np.arange(n) + 0.5) / n
        pts = a + t[:, None] * (b - a)
        px = projected(pts)
        centre_px = projected([[-1.0, -0.3, 0.2]])[0]
        along = (ub - ua) / np.linalg.norm(ub - ua)
        nrm = np.array([along[1], -along[0]])
        if (px[0] - centre_px) @ nrm < 0:
            nrm = -nrm
        probe = px + 2.0 * nrm
        far_pts = c.points_in_world[c.person == 1]
        for p, q in zip(pts, probe):
            s = cv2.pointPolygonTest(hull, (float(q[0]), float(q[1])), True)
            if abs(s) < 1.0 or not (0 <= q[0] < CAM.width and 0 <= q[1] < CAM.height):
                continue   # too close to the outline to call
            kept = bool(np.any(np.linalg.norm(far_pts - p, axis=1) < 1e-12))
            assert kept == (s < 0)
            checked += 1
            dropped += s > 0
    assert checked > 50 and 10 < dropped < checked - 10
    assert np.array_equal(np.unique(c.person), [0, 1])
    assert c.face[c.person == 1].max() < 12     # faces index each person's own mesh


# ----- compiled path == numpy path, bit for bit ---------------------------------------------

FIELDS = ("pixels", "points_in_world", "depth", "face", "link", "person", "normal_2d", "mask",
          "person_masks")
FORCE_FIELDS = ("kept", "T", "gradient", "forces_2d", "forces_3d", "direction_3d", "resultant_2d")


def both_paths(fn, monkeypatch):
    compiled = fn()
    with monkeypatch.context() as m:
        m.setattr(mc, "_kernels", None)
        m.setattr(forces_mod, "_kernels", None)
        reference = fn()
    return compiled, reference


def assert_same(a, b, names):
    for name in names:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)


@pytest.mark.parametrize("n_persons", [1, 2])
def test_compiled_contour_and_forces_equal_numpy(body, synth, arms_out_pose, n_persons, monkeypatch):
    poses = [arms_out_pose, arms_out_pose.with_angles(SK, r_elbow_flexion=1.2)]
    poses[1] = type(poses[1])(poses[1].root_position + np.array([0.3, 0.6, 0.0]),
                              poses[1].root_rotvec, poses[1].angles)
    posed = [body.topology.pose(forward_kinematics(SK, body.dims, p)) for p in poses[:n_persons]]
    for cam in synth.ring(3, phase=0.1):
        field = synth.field_of(synth.silhouette(cam, poses[:n_persons]))
        bare = DistanceField(field.T, None, None, field.contour_mask, field.band_mask, field.backend)

        def run():
            c = project_model_contour(cam, posed)
            return c, contour_forces(cam, field, c), contour_forces(cam, bare, c)

        (c1, f1, g1), (c0, f0, g0) = both_paths(run, monkeypatch)
        assert len(c1) > 300
        assert_same(c1, c0, FIELDS)
        for k in ("pixels_t", "points_t", "boxes"):
            np.testing.assert_array_equal(c1._derived[k], c0._derived[k])
        for a, b in ((f1, f0), (g1, g0)):
            assert_same(a, b, FORCE_FIELDS)
            for k in ("gradient_t", "forces_3d_t", "direction_3d_t"):
                np.testing.assert_array_equal(a._derived[k], b._derived[k])
        assert f1.kept.sum() > (0.9 if n_persons == 1 else 0.5) * len(c1)


@pytest.fixture(scope="module")
def arms_out_pose(synth):
    return synth.STAND.with_angles(SK, r_shoulder_roll=0.3, l_shoulder_roll=0.3, r_elbow_flexion=0.4)


def test_distorted_camera_keeps_the_numpy_path(body, arms_out_pose, monkeypatch):
    cam = Camera.look_at("dist", 320, 240, centre_in_world=(3.0, 0.5, 1.2),
                         target_in_world=(0.0, 0.0, 0.9), focal_px=380.0,
                         dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    posed = [body.topology.pose(forward_kinematics(SK, body.dims, arms_out_pose))]
    calls = []
    monkeypatch.setattr(mc, "_project_compiled", lambda *a, **k: calls.append(1))
    c = project_model_contour(cam, posed)
    assert not calls and len(c) > 300


@pytest.mark.parametrize("with_gradient", [True, False])
def test_field_sample_at_the_border_equals_distance_field_sample(with_gradient):
    rng = np.random.default_rng(3)
    h, w = 37, 53
    T = (rng.normal(size=(h, w)) * 5).astype(np.float32)
    Tx, Ty = (rng.normal(size=(h, w)).astype(np.float32) for _ in range(2))
    field = DistanceField(T, Tx if with_gradient else None, Ty if with_gradient else None,
                          np.zeros((h, w), bool), np.zeros((h, w), bool), "test")
    # points at and beyond every border, and inside
    u = np.concatenate([rng.uniform(-0.7, w - 0.3, 400), [-0.5, 0.0, 0.5, w - 1.0, w - 1.5, w - 0.5],
                        np.full(6, 10.25)])
    v = np.concatenate([rng.uniform(-0.7, h - 0.3, 400), np.full(6, 7.5),
                        [-0.5, 0.0, 0.5, h - 1.0, h - 1.5, h - 0.5]])
    p_t = np.ascontiguousarray(np.stack([u, v]))
    s = field.sample(p_t.T)
    kept, T_k, unit, unit_r, f2, f2_r, res = kernels.single_person_forces(
        p_t, T, Tx if with_gradient else T, Ty if with_gradient else T, with_gradient,
        MIN_GRADIENT, 4.0)
    g = s.grad.T
    gnorm = np.hypot(g[0], g[1])
    ref_kept = s.in_image & (gnorm >= MIN_GRADIENT)
    np.testing.assert_array_equal(kept, ref_kept)
    np.testing.assert_array_equal(T_k, np.where(ref_kept, s.T, 0.0))
    np.testing.assert_array_equal(unit, np.where(ref_kept, g / np.where(ref_kept, gnorm, 1.0), 0.0))
    np.testing.assert_array_equal(unit_r, unit.T)
    np.testing.assert_array_equal(f2, -np.clip(T_k, -4.0, 4.0) * unit)
    np.testing.assert_array_equal(f2_r, f2.T)
    np.testing.assert_allclose(res, f2.sum(axis=1), rtol=1e-12, atol=1e-12)
    assert 0 < (~kept).sum() and kept.sum() > 300


# ----- the backward term's nearest-point search ----------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_nearest_within_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(1, 300)), int(rng.integers(1, 300))
    points = rng.uniform(0.0, rng.uniform(3.0, 200.0), (n, 2))
    queries = rng.uniform(-80.0, 280.0, (k, 2))  # many outside the points' box
    max_d = float(rng.uniform(2.0, 60.0))
    dist, index = kernels.nearest_within(points, queries, max_d, 4.0)
    all_d = np.linalg.norm(queries[:, None, :] - points[None, :, :], axis=2)
    best = all_d.min(axis=1)
    within = best <= max_d
    np.testing.assert_array_equal(np.isfinite(dist), within)
    np.testing.assert_allclose(dist[within], best[within], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(index[~within], -1)
    np.testing.assert_allclose(all_d[np.flatnonzero(within), index[within]], best[within], atol=1e-12)


def test_nearest_within_with_nothing_to_search():
    d, i = kernels.nearest_within(np.zeros((0, 2)), np.ones((3, 2)), 10.0, 4.0)
    assert np.isinf(d).all() and (i == -1).all()
    d, i = kernels.nearest_within(np.ones((3, 2)), np.zeros((0, 2)), 10.0, 4.0)
    assert d.shape == (0,) and i.shape == (0,)


def test_multi_person_rules_drop_what_whole_image_dilation_says(body, synth, arms_out_pose, path):
    """Two persons overlapping in the view, against a field of the first one moved aside:
    every rule drops points, and both paths keep exactly the points an independent
    computation keeps (rint lookups in the masks and in OpenCV's dilation of the whole
    masks, the rules written out here)."""
    other = type(arms_out_pose)(arms_out_pose.root_position + np.array([0.25, 0.3, 0.0]),
                                arms_out_pose.root_rotvec, arms_out_pose.angles)
    poses = [arms_out_pose, other]
    posed = [body.topology.pose(forward_kinematics(SK, body.dims, p)) for p in poses]
    aside = type(arms_out_pose)(arms_out_pose.root_position + np.array([0.0, 0.5, 0.0]),
                                arms_out_pose.root_rotvec, arms_out_pose.angles)
    cam = synth.ring(1, phase=0.1)[0]
    assert cam._pinhole
    field = synth.field_of(synth.silhouette(cam, [aside]))
    c = project_model_contour(cam, posed)
    f = contour_forces(cam, field, c, max_distance_px=20.0, person_margin_px=3.0)

    s = field.sample(c.pixels)
    gnorm = np.hypot(s.grad[:, 0], s.grad[:, 1])
    sampled = s.in_image & (gnorm >= MIN_GRADIENT)
    T = np.where(sampled, s.T, 0.0)
    unit = s.grad / np.where(sampled, gnorm, 1.0)[:, None]
    h, w = c.mask.shape
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))
    grown = [cv2.dilate(m.view(np.uint8), disc).view(bool) for m in c.person_masks]

    def at(masks, px):
        q = np.rint(px).astype(np.intp)
        ok = (q[:, 0] >= 0) & (q[:, 0] < w) & (q[:, 1] >= 0) & (q[:, 1] < h)
        out = np.zeros((len(masks), len(px)), bool)
        for k, m in enumerate(masks):
            out[k, ok] = m[q[ok, 1], q[ok, 0]]
        return out

    others = np.arange(2)[:, None] != c.person[None, :]
    in_other = (at(c.person_masks, c.pixels) & others).any(axis=0)
    onto = (at(grown, c.pixels - T[:, None] * unit) & others).any(axis=0) & (T != 0)
    far = np.abs(T) > 20.0
    for rule in (in_other, onto, far):
        assert (rule & sampled).sum() > 10
    np.testing.assert_array_equal(f.kept, sampled & ~(in_other | onto | far))
    assert np.all(f.T[~f.kept] == 0) and np.all(f.forces_2d[~f.kept] == 0)
    np.testing.assert_allclose(f.resultant_2d,
                               [f.forces_2d[c.person == k].sum(axis=0) for k in range(2)])
