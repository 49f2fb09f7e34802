"""Quad quality: Verdict's measures on hand-made quads (expected values worked out here from
Verdict's definitions), the summary's counts and shares, surface distances against analytic
offsets, and patch corner angles of an embedding."""

import numpy as np
import pytest
import pyvista as pv
from quad_cases import cube_quads

from layoutopt.embedding.embedding import embed_cage
from layoutopt.errors import EmbeddingError, MeshError
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.quads.quality import (
    patch_corner_angles,
    quad_quality,
    quad_triangles,
    quality_summary,
    surface_distance,
    surface_samples,
)
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.shapes import builtin

S3 = np.sqrt(3.0)


def planar(*xy) -> np.ndarray:
    return np.array([[x, y, 0.0] for x, y in xy])


def one(P) -> dict:
    q = quad_quality(P, np.array([[0, 1, 2, 3]]))
    return {
        k: float(getattr(q, k)[0])
        for k in ("scaled_jacobian", "min_angle", "max_angle", "aspect_ratio")
    }


def verdict_aspect(P) -> float:
    """Verdict's quad aspect ratio: longest edge times perimeter over 2 |e0 x e1 + e2 x e3|."""
    e = np.roll(P, -1, axis=0) - P
    L = np.linalg.norm(e, axis=1)
    return L.max() * L.sum() / (2 * np.linalg.norm(np.cross(e[0], e[1]) + np.cross(e[2], e[3])))


def test_unit_square():
    q = one(planar((0, 0), (1, 0), (1, 1), (0, 1)))
    assert q["scaled_jacobian"] == pytest.approx(1.0, abs=1e-15)
    assert q["max_angle"] == pytest.approx(90.0, abs=1e-12)
    assert q["min_angle"] == pytest.approx(90.0, abs=1e-12)
    assert q["aspect_ratio"] == pytest.approx(1.0, abs=1e-15)


def test_rhombus_60_degrees():
    # Unit sides, corner angles 60, 120, 60, 120: every corner's sine is sin 60.
    P = planar((0, 0), (1, 0), (1.5, S3 / 2), (0.5, S3 / 2))
    q = one(P)
    assert q["scaled_jacobian"] == pytest.approx(S3 / 2, rel=1e-12)
    assert q["min_angle"] == pytest.approx(60.0, rel=1e-12)
    assert q["max_angle"] == pytest.approx(120.0, rel=1e-12)
    # longest edge 1, perimeter 4, |e0 x e1| + |e2 x e3| = 2 sin 60
    assert q["aspect_ratio"] == pytest.approx(2 / S3, rel=1e-12)


def test_kite():
    # Tip (2, 0): 2 atan(1/2) = 53.13 degrees, sine 4/5; (-1, 0): 90; (0, +-1): 108.43 each.
    P = planar((0, -1), (2, 0), (0, 1), (-1, 0))
    q = one(P)
    tip = np.degrees(2 * np.arctan(0.5))
    assert q["scaled_jacobian"] == pytest.approx(0.8, rel=1e-12)
    assert q["min_angle"] == pytest.approx(tip, rel=1e-12)
    assert q["max_angle"] == pytest.approx((360 - 90 - tip) / 2, rel=1e-12)
    # longest edge sqrt 5, perimeter 2 sqrt 5 + 2 sqrt 2, twice the area 4 + 2
    assert q["aspect_ratio"] == pytest.approx(np.sqrt(5) * (2 * np.sqrt(5) + 2 * np.sqrt(2)) / 12)
    assert q["aspect_ratio"] == pytest.approx(verdict_aspect(P), rel=1e-12)


def test_reflex_quad_is_inverted():
    # P3 = (1.5, 0.5) is a reflex corner: e2 x e3 = -2 against the centre normal +z, and
    # |e2| |e3| = 2.5, so SJ = -0.8; its angle is 360 - acos(-0.6) degrees.
    P = planar((0, 0), (2, 0), (2, 2), (1.5, 0.5))
    q = one(P)
    assert q["scaled_jacobian"] == pytest.approx(-0.8, rel=1e-12)
    assert q["max_angle"] == pytest.approx(360 - np.degrees(np.arccos(-0.6)), rel=1e-12)
    assert q["max_angle"] > 180


def test_bow_tie_is_inverted():
    # Edges 1 and 3 cross at (1.5, 1.5); corners 2 and 3 turn the wrong way: sine -1/sqrt 2.
    q = one(planar((0, 0), (3, 0), (1, 2), (2, 2)))
    assert q["scaled_jacobian"] == pytest.approx(-1 / np.sqrt(2), rel=1e-12)
    assert q["scaled_jacobian"] <= 0


def test_scaled_jacobian_invariant_under_similarity():
    P = planar((0, -1), (2, 0), (0, 1), (-1, 0))
    a = np.radians(37.0)
    R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    moved = one(3.7 * P @ R.T + [1.0, -2.0, 5.0])
    for k, v in one(P).items():
        assert moved[k] == pytest.approx(v, rel=1e-12)


def test_values_equal_pyvista_per_measure():
    # A bumpy cube mesh: every measure, quad by quad, equals pyvista's filter run one measure
    # at a time (the module asks for all four in one call).
    V, Q = cube_quads(4)
    rng = np.random.default_rng(3)
    V = V + rng.normal(scale=0.15, size=V.shape)
    q = quad_quality(V, Q)
    cells = np.hstack([np.full((len(Q), 1), 4), Q]).ravel()
    poly = pv.PolyData(V, cells)
    for m in ("scaled_jacobian", "min_angle", "max_angle", "aspect_ratio"):
        ref = np.asarray(poly.cell_quality(m).cell_data[m])
        np.testing.assert_array_equal(getattr(q, m), ref)


def test_summary_counts_inverted_and_shares():
    # A cube of 4 x 4 x 6 quads; turn one quad into a reflex one by pushing a vertex across.
    V, Q = cube_quads(4)
    q0 = quad_quality(V, Q)
    assert np.allclose(q0.scaled_jacobian, 1.0) and np.allclose(q0.max_angle, 90.0)
    s0 = quality_summary(V, Q)
    assert s0["inverted"] == 0 and s0["sj_min"] == pytest.approx(1.0)
    assert s0["max_angle_over_135"] == 0 and s0["irregular"] == 8
    assert s0["irregular_valence"] == {3: 8}
    # Vertex (2, 2, 0) on the bottom face z = 0 (interior, valence 4), moved inside one quad.
    v = int(np.flatnonzero(np.abs(V - [2, 2, 0]).sum(axis=1) < 1e-12)[0])
    W = V.copy()
    W[v] = [2.8, 2.8, 0.0]
    q = quad_quality(W, Q)
    s = quality_summary(W, Q, quality=q)
    bad = q.scaled_jacobian <= 0
    assert bad.sum() >= 1
    assert s["inverted"] == int(bad.sum())
    assert s["sj_min"] == pytest.approx(q.scaled_jacobian.min())
    assert s["sj_p1"] == pytest.approx(np.percentile(q.scaled_jacobian, 1))
    assert s["max_angle_over_150"] == pytest.approx((q.max_angle > 150).mean())
    assert s["max_angle_max"] > 180


def test_summary_rejects_non_quad_meshes():
    V, Q = cube_quads(2)
    with pytest.raises(MeshError, match="boundary"):
        quality_summary(V, Q[1:])
    with pytest.raises(MeshError, match="shape"):
        quad_quality(V, Q[:, :3])


def test_samples_cover_triangles():
    V = planar((0, 0), (1, 0), (0, 1))
    P, w = surface_samples(V, np.array([[0, 1, 2]]), order=5)
    assert len(P) == 3 + 6 and w.sum() == pytest.approx(0.5)
    inner = P[3:, :2]
    assert (inner > 0).all() and (inner.sum(axis=1) < 1).all()


def test_quad_triangles_cover_planar_quads():
    V, Q = cube_quads(3)
    Vt, Ft = quad_triangles(V, Q)
    T = Vt[Ft]
    area = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    assert area.sum() == pytest.approx(6 * 9.0)


def test_surface_distance_of_a_grown_copy():
    # Surface: the cube [0, 4]^3. Quads: the cube grown by s on every side. Every point of the
    # small cube is s from the big one (its face planes are s apart); a big cube's corner is
    # s sqrt 3 from the small cube's, and no point is further. The diagonal is 4 sqrt 3.
    s = 0.1
    V, Q = cube_quads(4)
    Vs, Fs = quad_triangles(V, Q)
    big = (V - 2.0) * (2.0 + s) / 2.0 + 2.0
    d = surface_distance(big, Q, Vs, Fs)
    diag = 4 * S3
    assert d["diagonal"] == pytest.approx(diag)
    assert d["hausdorff_s2q"] == pytest.approx(s / diag, rel=1e-9)
    assert d["rms_s2q"] == pytest.approx(s / diag, rel=1e-9)
    assert d["hausdorff_q2s"] == pytest.approx(s * S3 / diag, rel=1e-9)
    # Every point of the big cube is at least s away, none more than s sqrt 3.
    assert s / diag * (1 - 1e-9) <= d["rms_q2s"] <= s * S3 / diag
    assert d["hausdorff"] == pytest.approx(d["hausdorff_q2s"])
    assert min(d["rms_q2s"], d["rms_s2q"]) <= d["rms"] <= max(d["rms_q2s"], d["rms_s2q"])


def test_surface_distance_of_the_same_surface_is_zero():
    V, Q = cube_quads(3)
    d = surface_distance(V, Q, *quad_triangles(V, Q))
    assert d["hausdorff"] < 1e-12 and d["rms"] < 1e-12


def first_direction(emb, arc: int, from_start: bool) -> np.ndarray:
    """Direction of an arc's first straight piece leaving its first (or last) corner."""
    P, _ = emb.arc_geometry(arc)
    return P[1] - P[0] if from_start else P[-2] - P[-1]


def test_patch_corner_angles_of_a_cube_layout():
    # Reference: in the corner's face, the counter-clockwise angle from the patch's outgoing
    # side to its incoming side, from the arcs' first straight pieces; the patches around a
    # corner fill its 360 degrees.
    mesh = TriMesh(*builtin("rounded_cube"), name="rounded cube").normalized()
    layout, emb = embed_cage(mesh, *cube_cage(1, fit_to=mesh.V), transform=False)
    A = patch_corner_angles(emb)
    assert A.shape == (6, 4)
    ref = np.zeros_like(A)
    node = np.zeros(A.shape, dtype=np.int64)
    for p, cyc in enumerate(layout.patches):
        for k, (a, s) in enumerate(cyc):
            b, t = cyc[k - 1]
            node[p, k] = layout.arcs[a][0 if s > 0 else -1]
            out = first_direction(emb, a, s > 0)
            back = first_direction(emb, b, t < 0)
            n = mesh.face_normals[emb.nodes.face[node[p, k]]]
            ref[p, k] = np.degrees(np.arctan2(n @ np.cross(out, back), out @ back)) % 360
    np.testing.assert_allclose(A, ref, atol=1e-6)
    around = np.bincount(node.ravel(), weights=A.ravel(), minlength=layout.num_nodes)
    np.testing.assert_allclose(around[layout.is_corner], 360.0, rtol=1e-12)
    assert (A > 90).all() and (A < 150).all()  # three patches per corner: near 120 each


def test_patch_corner_angles_refuse_invalid_embeddings(sphere_cube):
    _, emb = sphere_cube
    # Swap two corners' positions: the arcs cross.
    far = emb.moved(np.where(emb.layout.is_corner[:, None], [[0.9, 0.0]], 0.0))
    with pytest.raises(EmbeddingError, match="invalid embedding"):
        patch_corner_angles(far)
