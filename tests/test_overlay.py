"""Tests of the overlay: tessellation invariants, provenance, patches and validity reasons.

Test inputs are built here without a geodesic engine, with paths whose pieces are exactly
straight inside every face:

* flat charts (a plane, the (u, v) grid of a torus, where each triangle is affine in (u, v)):
  straight lines of the chart, traced face by face;
* convex meshes around the origin (sphere, subdivided box): cuts by planes through the origin,
  which is how the cube's edges project centrally onto the surface.

The last sections use real embeddings (cages from :mod:`layoutopt.layout.init`, geodesic paths with
vertex passages) and the distortion energy on their overlays.
"""

from __future__ import annotations

import re
import types

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from layoutopt.errors import MeshError
from layoutopt.layout.layout import Layout
from layoutopt.overlay import overlay
from layoutopt.overlay.overlay import build_overlay
from layoutopt.overlay.record import side_faces
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints, barycentric

# ---------------------------------------------------------------------------- helpers


def cross2(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def bary2(T, q):
    """Barycentrics of the 2D point ``q`` in the 2D triangle ``T`` (3, 2)."""
    a, b, c = T
    den = cross2(b - a, c - a)
    l1 = cross2(q - a, c - a) / den
    l2 = cross2(b - a, q - a) / den
    return np.array([1 - l1 - l2, l1, l2])


def walk_line(mesh, UV, f, p, q):
    """Crossings of the chart line ``p -> q`` starting in face ``f``; charts ``UV (m, 3, 2)``
    may differ between neighbours by a translation. Returns edges, t, end face."""
    T = UV[f].copy()
    entry, edges, ts = -1, [], []
    while bary2(T, q).min() < 0:
        d = q - p
        for i in range(3):
            A, B = T[i], T[(i + 1) % 3]
            den = cross2(d, B - A)
            if i == entry or den == 0:
                continue
            s, tau = cross2(A - p, B - A) / den, cross2(A - p, d) / den
            if 0 < tau < 1 and s > 0:
                break
        else:
            raise AssertionError("line leaves no edge")
        e = mesh.FE[f, i]
        edges.append(e)
        ts.append(tau if mesh.F[f, i] == mesh.E[e, 0] else 1 - tau)
        g, j = mesh.FF[f, i], mesh.FFi[f, i]
        assert g >= 0, "line leaves the surface"
        T = UV[g] + (T[(i + 1) % 3] - UV[g][j])
        f, entry = g, j
    return edges, ts, f


def locate_chart(UV, q, period=None):
    """(face, bary) of chart point ``q``; with a period, each face tries its nearest translate."""
    best = (-1, None, -np.inf)
    for f in range(len(UV)):
        qq = q if period is None else UV[f, 0] + (q - UV[f, 0] + period / 2) % period - period / 2
        b = bary2(UV[f], qq)
        if b.min() > best[2]:
            best = (f, b, b.min())
    assert best[2] > 1e-6, "node too close to an edge"
    return best[0], best[1]


def ray_hits(mesh, dirs):
    """Surface points where rays from the origin along ``dirs`` (k, 3) leave a star-shaped mesh."""
    P = mesh.V[mesh.F]
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    faces, barys = [], []
    for d in np.atleast_2d(dirs):
        h = np.cross(d, e2)
        a = np.einsum("ij,ij->i", e1, h)
        s = -P[:, 0]
        u = np.einsum("ij,ij->i", s, h) / a
        qv = np.cross(s, e1)
        v = (qv @ d) / a
        lam = np.einsum("ij,ij->i", e2, qv) / a
        ok = (u >= 0) & (v >= 0) & (u + v <= 1) & (lam > 0)
        f = int(np.flatnonzero(ok)[0])
        faces.append(f)
        barys.append([1 - u[f] - v[f], u[f], v[f]])
    b = np.array(barys)
    assert b.min() > 1e-6, "a node landed too close to an edge; change the seed"
    return SurfacePoints(faces, b)


def cut_path(mesh, fa, pa, fb, pb):
    """Crossings of the short way from ``pa`` to ``pb`` along the cut by the plane through them
    and the origin."""
    nrm = np.cross(pa, pb)
    s = mesh.V @ nrm
    tan = pb - pa * (pa @ pb) / (pa @ pa)
    f, entry, edges, ts = fa, -1, [], []
    while f != fb:
        cands = []
        for e in mesh.FE[f]:
            e0, e1 = mesh.E[e]
            if e != entry and (s[e0] > 0) != (s[e1] > 0):
                tt = s[e0] / (s[e0] - s[e1])
                cands.append((e, tt, (1 - tt) * mesh.V[e0] + tt * mesh.V[e1]))
        if entry < 0:
            cands = [c for c in cands if (c[2] - pa) @ tan > 0]
        assert len(cands) == 1 and len(edges) < mesh.num_faces
        e, tt, _ = cands[0]
        edges.append(e)
        ts.append(tt)
        f = mesh.EF[e, 0] if mesh.EF[e, 1] == f else mesh.EF[e, 1]
        entry = e
    return edges, ts


def subdivide(polys, num_corners, k):
    """Insert ``k - 1`` samples on every corner-to-corner side of corner polygons.

    Returns polygons over all nodes and a recipe per node: ``(a, b, s)``, the node at fraction
    ``s`` from corner ``a`` to corner ``b`` (corners are ``(c, c, 0)``).
    """
    recipe = [(c, c, 0.0) for c in range(num_corners)]
    chains = {}

    def chain(a, b):
        if (b, a) in chains:
            return chains[(b, a)][::-1]
        if (a, b) not in chains:
            ids = [a] + list(range(len(recipe), len(recipe) + k - 1)) + [b]
            recipe.extend((a, b, i / k) for i in range(1, k))
            chains[(a, b)] = ids
        return chains[(a, b)]

    out = []
    for poly in polys:
        nodes = []
        for a, b in zip(poly, poly[1:] + poly[:1]):
            nodes += chain(a, b)[:-1]
        out.append(nodes)
    return out, recipe


def flat_paths(mesh, UV, layout, nodes, chart_pos, disp=None):
    """Crossings of straight chart segments between the layout's consecutive nodes.

    ``chart_pos (N, 2)`` node positions; ``disp(x, y)`` the chart displacement from node ``x`` to
    ``y`` (default ``chart_pos[y] - chart_pos[x]``; needed on periodic charts).
    """
    offsets, edges, ts = [0], [], []
    for x, y in layout.segments:
        p = nodes.bary[x] @ UV[nodes.face[x]]
        d = chart_pos[y] - chart_pos[x] if disp is None else disp(x, y)
        e, tt, fend = walk_line(mesh, UV, nodes.face[x], p, p + d)
        assert fend == nodes.face[y]
        edges += e
        ts += tt
        offsets.append(len(edges))
    return np.array(offsets), np.array(edges, np.int64), np.array(ts)


def cut_paths(mesh, layout, nodes):
    X = nodes.positions(mesh)
    offsets, edges, ts = [0], [], []
    for x, y in layout.segments:
        e, tt = cut_path(mesh, nodes.face[x], X[x], nodes.face[y], X[y])
        edges += e
        ts += tt
        offsets.append(len(edges))
    return np.array(offsets), np.array(edges, np.int64), np.array(ts)


# ---- layouts

SCHLEGEL = [[4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7], [3, 2, 1, 0]]


def schlegel_pos(lo=0.13, hi=0.87, ilo=0.39, ihi=0.61):
    """Corner positions of the planar cube drawing (outer square 0..3, inner square 4..7)."""
    return np.array(
        [[lo, lo], [hi, lo], [hi, hi], [lo, hi], [ilo, ilo], [ihi, ilo], [ihi, ihi], [ilo, ihi]]
    )


def recipe_positions(recipe, corner_pos):
    return np.array([(1 - s) * corner_pos[a] + s * corner_pos[b] for a, b, s in recipe])


def plane_case(nx, k, jitter=0.2, seed=1, move=None):
    """Planar cube drawing with ``k`` segments per arc on a (jittered) unit-square plane mesh."""
    mesh = TriMesh(*shapes.plane(nx, nx, jitter=jitter, seed=seed))
    UV = mesh.V[mesh.F][:, :, :2]
    polys, recipe = subdivide(SCHLEGEL, 8, k)
    pos = recipe_positions(recipe, schlegel_pos())
    for node, q in (move or {}).items():
        pos[node] = q
    layout = Layout(len(pos), polys)
    fb = [locate_chart(UV, q) for q in pos]
    nodes = SurfacePoints([x[0] for x in fb], [x[1] for x in fb])
    return mesh, layout, nodes, flat_paths(mesh, UV, layout, nodes, pos), pos


def cube_corner_dirs(rot):
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return signs, signs @ rot.as_matrix().T


def cube_polygons(signs):
    """Corner cycles of the cube's faces, counter-clockwise seen from outside; and face keys."""
    polys, keys = [], []
    for axis in range(3):
        for sg in (-1, 1):
            ids = np.flatnonzero(signs[:, axis] == sg)
            nrm = np.zeros(3)
            nrm[axis] = sg
            v1 = np.roll(nrm, 1)
            v2 = np.cross(nrm, v1)
            ang = np.arctan2(signs[ids] @ v2, signs[ids] @ v1)
            polys.append([int(i) for i in ids[np.argsort(ang)]])
            keys.append((axis, sg))
    return polys, keys


def box_mesh(levels=3):
    b = trimesh.creation.box(extents=(2, 2, 2))
    V, F = np.asarray(b.vertices), np.asarray(b.faces)
    for _ in range(levels):
        V, F = trimesh.remesh.subdivide(V, F)
    return TriMesh(V, F)


def cube_case(mesh, k=3, seed=3, reverse=False, move=None):
    """The cube layout projected centrally onto a convex mesh, arcs along plane cuts."""
    rot = Rotation.random(random_state=seed)
    signs, dirs = cube_corner_dirs(rot)
    polys, keys = cube_polygons(signs)
    if reverse:
        polys = [p[::-1] for p in polys]
    polys_s, recipe = subdivide(polys, 8, k)
    D = np.array([(1 - s) * dirs[a] + s * dirs[b] for a, b, s in recipe])
    for node, d in (move or {}).items():
        D[node] = d
    layout = Layout(len(D), polys_s)
    nodes = ray_hits(mesh, D)
    return layout, nodes, cut_paths(mesh, layout, nodes), rot, keys


# ---- invariant checks


def face_areas(V, F):
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)


def assert_manifold(V, F, chi):
    """Closed/bounded oriented 2-manifold with Euler characteristic ``chi``.

    Uses TriMesh validation; when it rejects a sliver as degenerate, checks edges and vertex
    fans directly.
    """
    try:
        m = TriMesh(V, F)
        assert m.euler_characteristic == chi
        return
    except MeshError as exc:
        assert "degenerate" in str(exc), str(exc)
    nv = len(V)
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    assert len(np.unique(he[:, 0] * nv + he[:, 1])) == len(he), "a directed edge repeats"
    und = np.sort(he, axis=1)
    codes, cnt = np.unique(und[:, 0] * nv + und[:, 1], return_counts=True)
    assert cnt.max() <= 2
    assert len(np.unique(F)) == nv
    # vertex fans: corners at v linked across edges at v; one fan per vertex
    m = TriMesh(V, F, validate=False)
    m._check_vertex_manifold()
    assert nv - len(codes) + len(F) == chi


def check_overlay(mesh, ov, nodes, offsets, edges, t, chi, vertex=None):
    """Area, containment, provenance, manifoldness and arc-edge chains of an overlay.

    With ``vertex`` (vertex passages), flagged crossings may be snapped: then they are no overlay
    vertex and their segment's arc runs through the flagged target vertex.
    """
    F, V = ov.F, ov.V
    A = face_areas(V, F)
    per_face = np.bincount(ov.face_of_target, weights=A, minlength=mesh.num_faces)
    np.testing.assert_allclose(per_face, mesh.face_areas, rtol=0, atol=1e-12)
    assert abs(A.sum() - mesh.total_area) <= 1e-12
    # every overlay face inside its target face
    b = barycentric(mesh, np.repeat(ov.face_of_target, 3), V[F.ravel()])
    assert b.min() >= -1e-12 and b.max() <= 1 + 1e-12
    # orientation like the target face (slivers aside)
    cr = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    signed = np.einsum("ij,ij->i", cr, mesh.face_normals[ov.face_of_target])
    big = A > 1e-9 * mesh.face_areas[ov.face_of_target]
    assert (signed[big] > 0).all()
    # provenance: target vertices, the crossings that stay crossings (flat order), nodes
    n, K = mesh.num_vertices, len(edges)
    K1 = int((ov.vkind == 1).sum())
    np.testing.assert_array_equal(ov.vkind, np.repeat([0, 1, 2], [n, K1, len(nodes)]))
    np.testing.assert_array_equal(ov.vref[:n], np.arange(n))
    np.testing.assert_array_equal(ov.vref[n + K1 :], np.arange(len(nodes)))
    kept = ov.vref[n : n + K1]
    gone = np.setdiff1d(np.arange(K), kept)
    assert (np.diff(kept) > 0).all()
    if vertex is None:
        assert len(gone) == 0
    else:
        assert (vertex[gone] >= 0).all(), "only vertex passages are snapped"
        kseg = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
        on_arc = {(int(s), int(v)) for s, uv in zip(ov.arc_edge_segment, ov.arc_edges) for v in uv}
        assert all((int(kseg[k]), int(vertex[k])) in on_arc for k in gone)
    np.testing.assert_array_equal(ov.V[:n], mesh.V)
    E = mesh.E[edges[kept]]
    tk = t[kept]
    np.testing.assert_allclose(
        ov.V[n : n + K1],
        (1 - tk)[:, None] * mesh.V[E[:, 0]] + tk[:, None] * mesh.V[E[:, 1]],
        atol=1e-15,
    )
    np.testing.assert_allclose(ov.V[n + K1 :], nodes.positions(mesh), atol=1e-15)
    assert_manifold(V, F, chi)
    # arc edges: overlay edges, chained from segments[s, 0] to segments[s, 1]
    nv = len(V)
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    dcodes = set((he[:, 0] * nv + he[:, 1]).tolist())
    ae = ov.arc_edges
    assert all(a * nv + b in dcodes and b * nv + a in dcodes for a, b in ae)
    assert (ae[:, 0] != ae[:, 1]).all()
    seg = ov.arc_edge_segment
    assert (np.diff(seg) >= 0).all()
    same = seg[1:] == seg[:-1]
    np.testing.assert_array_equal(ae[1:, 0][same], ae[:-1, 1][same])
    assert (ov.vkind[ae[np.r_[True, ~same], 0]] == 2).all()  # segments run node to node
    assert (ov.vkind[ae[np.r_[~same, True], 1]] == 2).all()
    return A


def assert_left_labels(ov, layout):
    """The face on the left of every arc edge carries the patch on the segment's left."""
    F = ov.F
    left = {}
    for f in range(len(F)):
        for i in range(3):
            left[(F[f, i], F[f, (i + 1) % 3])] = f
    sides = layout.segment_sides()
    for (a, b), s in zip(ov.arc_edges, ov.arc_edge_segment):
        assert ov.patch_of_face[left[(a, b)]] == sides[s, 0]
        assert ov.patch_of_face[left[(b, a)]] == sides[s, 1]


def shoelace(P):
    return 0.5 * np.sum(cross2(P, np.roll(P, -1, axis=0)))


# ---------------------------------------------------------------------------- tests


@pytest.mark.parametrize("nx,k,jitter", [(3, 5, 0.25), (8, 3, 0.2), (20, 2, 0.3), (12, 1, 0.05)])
def test_plane_tessellation_and_patches(nx, k, jitter):
    mesh, layout, nodes, (offsets, edges, t), pos = plane_case(nx, k, jitter=jitter)
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t)
    A = check_overlay(mesh, ov, nodes, offsets, edges, t, chi=1)
    # The plane has a boundary: the region outside the outer square is an annulus.
    outer = 5
    assert not ov.is_valid
    assert ov.reason == f"patch {outer} is not a disk (Euler characteristic 0, 2 boundary loops)"
    np.testing.assert_array_equal(ov.patch_euler, [1, 1, 1, 1, 1, 0])
    np.testing.assert_array_equal(ov.patch_loops, [1, 1, 1, 1, 1, 2])
    assert_left_labels(ov, layout)
    # patch areas are the areas of the drawing's polygons
    corner = schlegel_pos()
    area = np.bincount(ov.patch_of_face, weights=A, minlength=6)
    for p, poly in enumerate(SCHLEGEL[:5]):
        assert abs(area[p] - shoelace(corner[poly])) < 1e-12
    assert abs(area[outer] - (mesh.total_area + shoelace(corner[SCHLEGEL[outer]]))) < 1e-12
    assert ov.corner_mask.sum() == 8
    assert ov.stats["flipped_faces"] == 0
    # straight arcs through their samples: no ear of three samples / crossings of one arc
    assert ov.stats["side_faces"] == 0 == len(side_faces(ov, layout))


def test_plane_case_exercises_shared_faces_and_edges():
    """The coarse case has several nodes per face and paths per edge, and node-to-node pieces."""
    mesh, layout, nodes, (offsets, edges, t), _ = plane_case(3, 5, jitter=0.25)
    assert np.bincount(nodes.face).max() >= 3
    assert np.bincount(edges).max() >= 3
    assert (np.diff(offsets) == 0).sum() >= 5
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t)
    assert np.bincount(ov.face_of_target).max() >= 15


@pytest.mark.parametrize("which", ["sphere", "box"])
def test_cube_layout_on_convex_mesh(which):
    mesh = TriMesh(*shapes.icosphere(3)) if which == "sphere" else box_mesh(3)
    layout, nodes, (offsets, edges, t), rot, keys = cube_case(mesh, k=3, seed=3)
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t)
    assert ov.is_valid, ov.reason
    assert ov.reason == ""
    A = check_overlay(mesh, ov, nodes, offsets, edges, t, chi=2)
    assert len(np.unique(ov.patch_of_face)) == 6
    np.testing.assert_array_equal(ov.patch_euler, np.ones(6))
    np.testing.assert_array_equal(ov.patch_loops, np.ones(6))
    assert_left_labels(ov, layout)
    assert ov.stats["side_faces"] == 0 == len(side_faces(ov, layout))
    # Independent labels: the arcs are central projections of the rotated cube's edges, so a
    # face belongs to the cube face whose axis dominates its centroid in the cube's frame.
    C = ov.V[ov.F].mean(axis=1) @ rot.as_matrix()
    mag = np.sort(np.abs(C), axis=1)
    clear = (mag[:, 2] - mag[:, 1]) > 1e-9 * mag[:, 2]
    axis = np.argmax(np.abs(C), axis=1)
    key_id = {key: i for i, key in enumerate(keys)}
    expected = np.array([key_id[(a, int(np.sign(C[f, a])))] for f, a in enumerate(axis)])
    np.testing.assert_array_equal(ov.patch_of_face[clear], expected[clear])
    assert clear.mean() > 0.95
    assert abs(A.sum() - mesh.total_area) < 1e-12


def test_a_division_by_zero_in_the_tessellation_is_an_invalid_overlay(monkeypatch):
    """Numba raises ZeroDivisionError on a degenerate arrangement; the overlay reports it as
    invalid, so backtracking and the repair treat it like any other failure."""
    mesh = TriMesh(*shapes.icosphere(3))
    layout, nodes, (offsets, edges, t), _, _ = cube_case(mesh, k=3, seed=3)

    def divides_by_zero(*args):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(overlay.kern, "tessellate", divides_by_zero)
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t)
    assert not ov.is_valid
    assert ov.reason == "tessellation failed: degenerate arrangement in a target face"


def test_torus_grid_layout_is_valid():
    nu, nv = 24, 12
    mesh = TriMesh(*shapes.torus(nu, nv))
    ij = np.stack(np.unravel_index(np.arange(mesh.num_vertices), (nu, nv)), 1).astype(float)
    period = np.array([nu, nv], float)
    UV = ij[mesh.F]
    UV = UV[:, :1] + (UV - UV[:, :1] + period / 2) % period - period / 2
    g = 3
    corner = np.array([[0.37 + i * nu / g, 0.61 + j * nv / g] for i in range(g) for j in range(g)])
    polys = [
        [i * g + j, ((i + 1) % g) * g + j, ((i + 1) % g) * g + (j + 1) % g, i * g + (j + 1) % g]
        for i in range(g)
        for j in range(g)
    ]

    def wrap(d):
        return (d + period / 2) % period - period / 2

    k = 3
    polys_s, recipe = subdivide(polys, g * g, k)
    pos = np.array([corner[a] + s * wrap(corner[b] - corner[a]) for a, b, s in recipe])
    layout = Layout(len(pos), polys_s)
    fb = [locate_chart(UV, q % period, period) for q in pos]
    nodes = SurfacePoints([x[0] for x in fb], [x[1] for x in fb])
    offsets, edges, t = flat_paths(
        mesh, UV, layout, nodes, pos, disp=lambda x, y: wrap(pos[y] - pos[x])
    )
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t)
    assert ov.is_valid, ov.reason
    check_overlay(mesh, ov, nodes, offsets, edges, t, chi=0)
    np.testing.assert_array_equal(ov.patch_euler, np.ones(g * g))
    assert_left_labels(ov, layout)


def test_local_cube_on_torus_leaves_a_non_disk():
    """A genus-0 layout drawn in a small part of a torus: the outer patch has genus 1."""
    nu, nv = 24, 12
    mesh = TriMesh(*shapes.torus(nu, nv))
    ij = np.stack(np.unravel_index(np.arange(mesh.num_vertices), (nu, nv)), 1).astype(float)
    UV = ij[mesh.F]
    ok = np.ptp(UV, axis=1).max(axis=1) <= 1  # faces that do not wrap around
    UV[~ok] += 1e3  # keep point location away from the seam
    polys, recipe = subdivide(SCHLEGEL, 8, 2)
    pos = recipe_positions(recipe, schlegel_pos() * np.array([8.0, 6.0]) + [3.1, 2.3])
    layout = Layout(len(pos), polys)
    fb = [locate_chart(UV, q) for q in pos]
    nodes = SurfacePoints([x[0] for x in fb], [x[1] for x in fb])
    offsets, edges, t = flat_paths(mesh, UV, layout, nodes, pos)
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t)
    check_overlay(mesh, ov, nodes, offsets, edges, t, chi=0)
    assert ov.reason == "patch 5 is not a disk (Euler characteristic -1, 1 boundary loops)"


def test_layout_inside_one_face():
    """A whole layout inside one target face (no crossings): bridged to the face's boundary."""
    mesh = TriMesh(*shapes.icosphere(2))
    f = 17
    T = mesh.V2[f]
    g = T.mean(axis=0)
    r = 0.3 * np.min(
        np.abs(cross2(np.roll(T, -1, 0) - T, g - T)) / np.linalg.norm(np.roll(T, -1, 0) - T, axis=1)
    )
    polys, recipe = subdivide(SCHLEGEL, 8, 2)
    pos = g + 2 * r * (recipe_positions(recipe, schlegel_pos()) - 0.5)
    layout = Layout(len(pos), polys)
    nodes = SurfacePoints(np.full(len(pos), f), np.array([bary2(T, q) for q in pos]))
    offsets = np.zeros(len(layout.segments) + 1, np.int64)
    edges, t = np.zeros(0, np.int64), np.zeros(0)
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t)
    assert ov.is_valid, ov.reason
    A = check_overlay(mesh, ov, nodes, offsets, edges, t, chi=2)
    area = np.bincount(ov.patch_of_face, weights=A, minlength=6)
    corner = g + 2 * r * (schlegel_pos() - 0.5)
    for p, poly in enumerate(SCHLEGEL[:5]):
        assert abs(area[p] - shoelace(corner[poly])) < 1e-12
    assert_left_labels(ov, layout)


def test_build_is_deterministic():
    mesh, layout, nodes, paths, _ = plane_case(8, 3)
    a = overlay.build(mesh, layout, nodes, *paths)
    b = overlay.build(mesh, layout, nodes, *paths)
    for name in ("V", "F", "face_edges", "patch_of_face", "arc_edges", "arc_edge_id"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_slivers_are_kept_and_counted():
    """A path passing 1e-13 away from a mesh vertex: tiny faces are kept and counted."""
    mesh = TriMesh(*shapes.plane(6, 6))
    UV = mesh.V[mesh.F][:, :, :2]
    v = np.array([0.5, 0.5])  # a mesh vertex
    eps = 1e-13
    corner = schlegel_pos(0.2, 0.8, 0.35, 0.65) + [0.013, 0.0]  # off the cells' diagonals
    corner[4] = v + [-0.15, -0.05 - eps]  # inner bottom side passes just below the vertex
    corner[5] = v + [0.15, 0.05 - eps]
    polys, recipe = subdivide(SCHLEGEL, 8, 1)
    pos = recipe_positions(recipe, corner)
    layout = Layout(len(pos), polys)
    fb = [locate_chart(UV, q) for q in pos]
    nodes = SurfacePoints([x[0] for x in fb], [x[1] for x in fb])
    offsets, edges, t = flat_paths(mesh, UV, layout, nodes, pos)
    assert min(t.min(), 1 - t.max()) < 1e-11
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t)
    check_overlay(mesh, ov, nodes, offsets, edges, t, chi=1)
    assert ov.stats["tiny_faces"] >= 1
    assert ov.stats["tiny_faces"] == int(
        (
            face_areas(ov.V, ov.F) < overlay.TINY_AREA_RATIO * mesh.face_areas[ov.face_of_target]
        ).sum()
    )
    assert ov.reason.startswith("patch 5 is not a disk")


def flag_passages(mesh, edges, t, tol=1e-11):
    """Vertex passages the way the geodesic engine reports them: crossings closer than ``tol`` to
    an end of their edge are flagged with that vertex and moved ``T_EPS`` off it."""
    from layoutopt.embedding.geodesic import T_EPS

    t = t.copy()
    vertex = -np.ones(len(t), np.int64)
    lo, hi = t < tol, t > 1 - tol
    vertex[lo], vertex[hi] = mesh.E[edges[lo], 0], mesh.E[edges[hi], 1]
    t[lo], t[hi] = T_EPS, 1 - T_EPS
    return t, vertex


def test_vertex_passage_is_snapped():
    """The sliver case with its crossings next to the vertex flagged as a passage: the arc runs
    through the vertex and the slivers are gone."""
    mesh = TriMesh(*shapes.plane(6, 6))
    UV = mesh.V[mesh.F][:, :, :2]
    v = np.array([0.5, 0.5])
    corner = schlegel_pos(0.2, 0.8, 0.35, 0.65) + [0.013, 0.0]
    corner[4] = v + [-0.15, -0.05 - 1e-13]
    corner[5] = v + [0.15, 0.05 - 1e-13]
    polys, recipe = subdivide(SCHLEGEL, 8, 1)
    pos = recipe_positions(recipe, corner)
    layout = Layout(len(pos), polys)
    fb = [locate_chart(UV, q) for q in pos]
    nodes = SurfacePoints([x[0] for x in fb], [x[1] for x in fb])
    offsets, edges, t = flat_paths(mesh, UV, layout, nodes, pos)
    t, vertex = flag_passages(mesh, edges, t)
    vid = int(np.flatnonzero(np.all(np.abs(mesh.V[:, :2] - v) < 1e-12, axis=1))[0])
    assert set(vertex[vertex >= 0].tolist()) == {vid}
    plain = overlay.build(mesh, layout, nodes, offsets, edges, t)
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t, vertex=vertex)
    check_overlay(mesh, ov, nodes, offsets, edges, t, chi=1, vertex=vertex)
    assert ov.reason == plain.reason  # the plane's outer patch is an annulus either way
    assert ov.stats["snapped_crossings"] == (vertex >= 0).sum()
    assert ov.stats["vertex_passages"] == 1
    # the arc of the inner bottom side enters and leaves the vertex, in segment order
    s = int(np.flatnonzero((layout.segments == [4, 5]).all(1))[0])
    chain = ov.arc_edges[ov.arc_edge_segment == s]
    assert vid in chain[:, 1] and vid in chain[:, 0]
    assert np.flatnonzero(chain[:, 1] == vid)[0] + 1 == np.flatnonzero(chain[:, 0] == vid)[0]
    assert plain.stats["tiny_faces"] > 0 and plain.stats["min_area_ratio"] < 1e-12
    assert ov.stats["tiny_faces"] == 0 and ov.stats["min_area_ratio"] > 1e-6
    np.testing.assert_array_equal(ov.patch_euler, plain.patch_euler)


# ---- invalid embeddings


def segment_faces(mesh, nodes, layout, offsets, edges, s):
    """Faces along segment ``s`` (independent of the overlay's own sleeve reconstruction)."""
    f = int(nodes.face[layout.segments[s, 0]])
    out = [f]
    for e in edges[offsets[s] : offsets[s + 1]]:
        f = int(mesh.EF[e, 0] if mesh.EF[e, 1] == f else mesh.EF[e, 1])
        out.append(f)
    return out


def test_invalid_crossing_arcs_on_sphere():
    mesh = TriMesh(*shapes.icosphere(3))
    rot = Rotation.random(random_state=3)
    signs, dirs = cube_corner_dirs(rot)
    polys, _ = cube_polygons(signs)
    _, recipe = subdivide(polys, 8, 2)
    # the middle sample of the arc (+y, +z) side moved beyond the (-y, +z) arc
    a = int(np.flatnonzero((signs == [-1, 1, 1]).all(1))[0])
    b = int(np.flatnonzero((signs == [1, 1, 1]).all(1))[0])
    sample = next(i for i, (p, q, s) in enumerate(recipe) if {p, q} == {a, b})
    moved = rot.apply([0.0, -1.5, 1.0])
    layout, nodes, (offsets, edges, t), _, _ = cube_case(mesh, k=2, seed=3, move={sample: moved})
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t)
    assert not ov.is_valid
    hit = re.fullmatch(
        r"arcs cross: segments (\d+) \(arc \d+\) and (\d+) \(arc \d+\) intersect "
        r"in target face (\d+)",
        ov.reason,
    )
    assert hit, ov.reason
    s1, s2, face = map(int, hit.groups())
    moved_arc = {
        int(layout.segment_arc[s]) for s in np.flatnonzero((layout.segments == sample).any(1))
    }
    c = int(np.flatnonzero((signs == [-1, -1, 1]).all(1))[0])
    d = int(np.flatnonzero((signs == [1, -1, 1]).all(1))[0])
    other_arc = next(i for i, arc in enumerate(layout.arcs) if {arc[0], arc[-1]} == {c, d})
    assert {int(layout.segment_arc[s1]), int(layout.segment_arc[s2])} == moved_arc | {other_arc}
    assert face in segment_faces(mesh, nodes, layout, offsets, edges, s1)
    assert face in segment_faces(mesh, nodes, layout, offsets, edges, s2)
    # a best-effort tessellation is still returned, covering every target face
    assert ov.F.min() >= 0 and ov.F.max() < ov.num_vertices
    assert len(np.unique(ov.face_of_target)) == mesh.num_faces


def test_invalid_arc_crossing_itself():
    lo, hi = 0.13, 0.87
    # samples of the bottom outer arc (corner 0 -> 1) swapped along x and lifted: a loop
    polys, recipe = subdivide(SCHLEGEL, 8, 3)
    s1 = next(i for i, (a, b, s) in enumerate(recipe) if (a, b) == (0, 1) and s < 0.5)
    s2 = next(i for i, (a, b, s) in enumerate(recipe) if (a, b) == (0, 1) and s > 0.5)
    move = {s1: [lo + 0.66 * (hi - lo), lo + 0.1], s2: [lo + 0.33 * (hi - lo), lo + 0.1]}
    mesh, layout, nodes, paths, pos = plane_case(8, 3, move=move)
    ov = overlay.build(mesh, layout, nodes, *paths)
    arc = int(layout.segment_arc[np.flatnonzero((layout.segments == s1).any(1))[0]])
    sa, sb = layout.arc_segments[arc][[0, 2]]
    words = ov.reason.split()
    assert ov.reason.startswith(f"arcs cross: arc {arc} crosses itself (segments {sa} and {sb})")
    face = int(words[-1])
    # the two segments' straight lines meet at x = 0.5 on the chart: that point is in `face`
    P = pos[layout.segments[[sa, sb]]]
    d1, d2 = P[0, 1] - P[0, 0], P[1, 1] - P[1, 0]
    lam = cross2(P[1, 0] - P[0, 0], d2) / cross2(d1, d2)
    x = P[0, 0] + lam * d1
    assert bary2(mesh.V[mesh.F[face]][:, :2], x).min() >= 0


def test_invalid_mirrored_layout():
    """Every patch traversed clockwise: the cyclic order is reversed at every corner."""
    mesh = TriMesh(*shapes.icosphere(3))
    layout, nodes, paths, _, _ = cube_case(mesh, k=2, seed=5, reverse=True)
    ov = overlay.build(mesh, layout, nodes, *paths)
    first = min(int(c) for c in layout.rotation)
    expected = layout.rotation[first].tolist()
    assert ov.reason.startswith(f"cyclic order of arcs at corner {first} differs from the layout")
    assert ov.reason.endswith(f"the layout has {expected}")
    found = eval(ov.reason.split("segments ")[1].split(" run")[0])
    # three arcs: the reversed cycle is the only other cyclic order
    i = found.index(expected[0])
    assert found[i:] + found[:i] == [expected[0]] + expected[:0:-1]


def test_invalid_rotation_at_one_corner():
    mesh = TriMesh(*shapes.icosphere(3))
    layout, nodes, paths, _, _ = cube_case(mesh, k=2, seed=5)
    assert overlay.build(mesh, layout, nodes, *paths).is_valid
    c = sorted(int(c) for c in layout.rotation)[3]
    layout.rotation[c] = layout.rotation[c][::-1].copy()
    ov = overlay.build(mesh, layout, nodes, *paths)
    assert ov.reason.startswith(f"cyclic order of arcs at corner {c} differs")


def stub_from(layout, **changes):
    fields = (
        "num_nodes",
        "is_corner",
        "arcs",
        "patches",
        "segments",
        "segment_arc",
        "arc_segments",
    )
    data = {name: getattr(layout, name) for name in fields}
    data["rotation"] = dict(layout.rotation)
    data.update(changes)
    return types.SimpleNamespace(**data)


def test_invalid_missing_patch():
    mesh = TriMesh(*shapes.icosphere(3))
    layout, nodes, paths, _, _ = cube_case(mesh, k=2, seed=5)
    stub = stub_from(layout, patches=layout.patches[:-1])
    ov = overlay.build(mesh, stub, nodes, *paths)
    assert ov.reason == "the arcs cut the surface into 6 regions, the layout has 5 patches"


def test_invalid_inconsistent_labels():
    mesh = TriMesh(*shapes.icosphere(3))
    layout, nodes, paths, _, _ = cube_case(mesh, k=2, seed=5)
    arc = 4
    patches = [[(a, -s if a == arc else s) for a, s in cyc] for cyc in layout.patches]
    ov = overlay.build(mesh, stub_from(layout, patches=patches), nodes, *paths)
    hit = re.fullmatch(
        r"region of target face \d+ is bounded as patch (\d+) by segment \d+ and as patch (\d+) "
        r"by segment \d+",
        ov.reason,
    )
    assert hit, ov.reason
    left, right = layout.segment_sides()[layout.arc_segments[arc][0]]
    labels = set(map(int, hit.groups()))
    assert labels & {int(left), int(right)}
    assert len(labels) == 2


@pytest.mark.parametrize(
    "breakage,expected",
    [
        ("offsets", "offsets has shape"),
        ("edge_range", "crossed edge id is outside"),
        ("t", "outside (0, 1)"),
        ("sleeve", "do not bound one face"),
        ("node_face", "node face id is outside"),
        ("no_crossing", "crosses no edge"),
        ("vertex_shape", "vertex has shape"),
        ("vertex_off_edge", "which is not an end of its edge"),
    ],
)
def test_malformed_inputs_are_reported(breakage, expected):
    mesh, layout, nodes, (offsets, edges, t), _ = plane_case(8, 3)
    offsets, edges, t, nodes = offsets.copy(), edges.copy(), t.copy(), nodes.copy()
    vertex = None
    if breakage == "offsets":
        offsets = offsets[:-1]
    elif breakage == "edge_range":
        edges[3] = mesh.num_edges
    elif breakage == "t":
        t[2] = 1.0
    elif breakage == "sleeve":
        s = int(np.flatnonzero(np.diff(offsets) >= 3)[0])
        edges[offsets[s] + 1] = edges[offsets[s] + 2]
    elif breakage == "node_face":
        nodes.face[0] = -1
    elif breakage == "no_crossing":
        s = int(np.flatnonzero(np.diff(offsets) >= 1)[0])
        edges = np.delete(edges, np.arange(offsets[s], offsets[s + 1]))
        t = np.delete(t, np.arange(offsets[s], offsets[s + 1]))
        offsets[s + 1 :] -= offsets[s + 1] - offsets[s]
    elif breakage == "vertex_shape":
        vertex = -np.ones(len(t) - 1, np.int64)
    elif breakage == "vertex_off_edge":
        vertex = -np.ones(len(t), np.int64)
        vertex[4] = next(v for v in range(mesh.num_vertices) if v not in mesh.E[edges[4]])
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t, vertex=vertex)
    assert not ov.is_valid
    assert ov.reason.startswith("malformed input: ")
    assert expected in ov.reason
    assert "\n" not in ov.reason


def test_save_obj(tmp_path):
    mesh, layout, nodes, paths, _ = plane_case(8, 3)
    ov = overlay.build(mesh, layout, nodes, *paths)
    path = tmp_path / "overlay.obj"
    ov.save_obj(path)
    lines = path.read_text().splitlines()
    assert sum(ln.startswith("v ") for ln in lines) == ov.num_vertices
    groups, current, faces, arcs = {}, None, [], []
    for ln in lines:
        if ln.startswith("g "):
            current = ln[2:]
        elif ln.startswith("f "):
            groups[current] = groups.get(current, 0) + 1
            faces.append([int(x) - 1 for x in ln.split()[1:]])
        elif ln.startswith("l "):
            assert current == "arcs"
            arcs.append([int(x) - 1 for x in ln.split()[1:]])
    counts = np.bincount(ov.patch_of_face)
    assert groups == {f"patch_{p}": int(c) for p, c in enumerate(counts)}
    assert sorted(map(tuple, faces)) == sorted(map(tuple, ov.F.tolist()))
    np.testing.assert_array_equal(arcs, ov.arc_edges)


# ---- with the layout, geodesic and initialization modules


def embedded(shape, cage):
    from layoutopt.embedding.embedding import embed_cage

    mesh = TriMesh(*shapes.builtin(shape))
    mesh = mesh.normalized()
    Vc, polys = cage(mesh)
    layout, emb = embed_cage(mesh, Vc, polys, transform=False)
    return mesh, layout, emb


@pytest.mark.parametrize("snap", [False, True])
@pytest.mark.parametrize(
    "shape,chi,cage",
    [
        ("rounded_cube", 2, "cube"),
        ("torus", 0, "torus"),
    ],
)
def test_geodesic_embedding(shape, chi, cage, snap):
    from layoutopt.layout.init import cube_cage, torus_grid_cage

    if cage == "cube":
        make = lambda mesh: cube_cage(k=2, samples_per_arc=3, fit_to=mesh.V)  # noqa: E731
    else:

        def make(mesh):
            Vc, polys = torus_grid_cage(4, 3, samples_per_arc=2)
            return mesh.transform.apply(Vc), polys

    mesh, layout, emb = embedded(shape, make)
    p = emb.paths
    vertex = p.vertex if snap else None
    ov = overlay.build(mesh, layout, emb.nodes, p.offsets, p.edges, p.t, vertex=vertex)
    assert ov.is_valid, ov.reason
    check_overlay(mesh, ov, emb.nodes, p.offsets, p.edges, p.t, chi=chi, vertex=vertex)
    np.testing.assert_array_equal(ov.patch_euler, np.ones(layout.num_patches))
    np.testing.assert_array_equal(ov.patch_loops, np.ones(layout.num_patches))
    assert_left_labels(ov, layout)
    # every face of the sleeve of a segment holds that segment's arc edges, in order (snapped
    # passages skip the faces of their fans)
    for s in range(0, len(layout.segments), 7):
        faces = ov.arc_edge_face[ov.arc_edge_segment == s]
        sleeve = p.sleeve(s)
        if snap:
            rest = iter(sleeve.tolist())
            assert all(f in rest for f in faces.tolist())  # a subsequence
        else:
            np.testing.assert_array_equal(faces, sleeve)
    # unsnapped vertex passages leave slivers next to mesh vertices: counted, not dropped
    if (p.vertex >= 0).any() and not snap:
        assert ov.stats["tiny_faces"] > 0


def test_geodesic_embedding_with_a_sample_moved_across_an_arc():
    """A real embedding made invalid by moving one sample over a neighbouring arc."""
    from layoutopt.embedding.embedding import Embedding
    from layoutopt.embedding.geodesic import sleeve_from_polyline
    from layoutopt.layout.init import cube_cage
    from layoutopt.surface.points import locate

    mesh, layout, emb = embedded("rounded_cube", lambda m: cube_cage(1, 3, fit_to=m.V))
    arc0 = layout.arcs[0]
    sample = int(arc0[2])
    # the middle sample of arc 0 goes beyond the middle sample of the far side of a patch that
    # arc 0 bounds
    left, _ = layout.segment_sides()[layout.arc_segments[0][0]]
    far = next(a for a, _ in layout.patches[left] if not set(layout.arcs[a]) & set(arc0))
    target = layout.arcs[far][2]
    nodes = emb.nodes.copy()
    P = nodes.positions(mesh)
    moved, _ = locate(mesh, (P[target] + 0.3 * (P[target] - P[sample]))[None])
    nodes.face[sample], nodes.bary[sample] = moved.face[0], moved.bary[0]
    P = nodes.positions(mesh)
    sleeves = list(emb.sleeves)
    for s in np.flatnonzero((layout.segments == sample).any(axis=1)):
        a, b = layout.segments[s]
        w = np.linspace(0.0, 1.0, 50)[:, None]
        sleeves[s] = sleeve_from_polyline(mesh, (1 - w) * P[a] + w * P[b])
    p = Embedding(mesh, layout, nodes, sleeves).paths
    ov = overlay.build(mesh, layout, nodes, p.offsets, p.edges, p.t)
    hit = re.fullmatch(
        r"arcs cross: segments (\d+) \(arc (\d+)\) and (\d+) \(arc (\d+)\) intersect "
        r"in target face (\d+)",
        ov.reason,
    )
    assert hit, ov.reason
    s1, a1, s2, a2, face = map(int, hit.groups())
    assert 0 in (a1, a2)
    assert face in p.sleeve(s1) and face in p.sleeve(s2)


# ---- vertex passages and side faces on real embeddings (the acceptance cases)

#: Nodes closer than this (in barycentrics) to a target vertex or edge: cage corners and samples
#: that the initialization placed on the mesh's vertices and edges (pushed INSIDE_EPS inside).
DEGENERATE_BARY = 1e-8


@pytest.fixture(scope="module")
def real_embeddings():
    """The cube cage on a 5120-face icosphere and the 4 x 3 grid on a 64 x 32 torus.

    Both have vertex passages. Their cages also put nodes on target vertices and edges: the cube's
    corners land on icosphere vertices, the grid's samples on the torus's meridian edges. The
    nodes are re-projected with the tight INSIDE_EPS margin (``embed_cage`` itself keeps nodes
    NODE_MARGIN inside), so the overlay meets the degenerate positions moves can produce.
    """
    from layoutopt.layout.init.procedural import cube_cage, torus_grid_cage

    sphere = TriMesh(*shapes.icosphere(4))
    torus = TriMesh(*shapes.torus(64, 32))
    out = {}
    for name, mesh, (Vc, polys) in (
        ("sphere", sphere, cube_cage(k=2, samples_per_arc=2, fit_to=sphere.V)),
        ("torus", torus, torus_grid_cage(4, 3, samples_per_arc=2)),
    ):
        out[name] = (mesh, *tight_embedding(mesh, Vc, polys))
    return out


def tight_embedding(mesh, Vc, polys):
    """``embed_cage`` with the nodes re-projected at the tight INSIDE_EPS margin (on vertices and
    edges where the cage touches them)."""
    from layoutopt.embedding.embedding import Embedding, embed_cage
    from layoutopt.surface.points import locate

    layout, emb = embed_cage(mesh, Vc, polys, transform=False)
    tight, _ = locate(mesh, Vc)
    assert np.array_equal(tight.face, emb.nodes.face)
    return layout, Embedding(mesh, layout, tight, emb.sleeves)


def pushed_inside(emb, eps=1e-4):
    """The embedding with every node at least ``eps`` (barycentric) inside its face."""
    from layoutopt.embedding.embedding import Embedding

    b = np.maximum(emb.nodes.bary, eps)
    b /= b.sum(axis=1, keepdims=True)
    return Embedding(emb.mesh, emb.layout, SurfacePoints(emb.nodes.face.copy(), b), emb.sleeves)


def area_ratios(mesh, ov):
    return face_areas(ov.V, ov.F) / mesh.face_areas[ov.face_of_target]


def near_degenerate_nodes(mesh, emb, ov, radius=1e-6):
    """Overlay faces with a vertex within ``radius`` mean edge lengths of a node that lies on a
    target vertex or edge (``DEGENERATE_BARY``)."""
    from scipy.spatial import cKDTree

    b = emb.nodes.bary
    bad = emb.node_positions()[b.min(axis=1) < DEGENERATE_BARY]
    if not len(bad):
        return np.zeros(len(ov.F), bool)
    d, _ = cKDTree(bad).query(ov.V)
    return (d < radius * mesh.mean_edge_length)[ov.F].any(axis=1)


def point_edge_distances(X, T):
    """(k, 3) distances of the points ``X`` (k, 3) to the three edges of the triangles ``T``."""
    A, B = T, np.roll(T, -1, axis=1)
    AB, AX = B - A, X[:, None, :] - A
    s = np.clip(np.einsum("kij,kij->ki", AX, AB) / np.einsum("kij,kij->ki", AB, AB), 0, 1)
    return np.linalg.norm(AX - s[..., None] * AB, axis=2)


def distortion_at(emb, ov, system, d):
    """Distortion energy (Objective's default weights) of the overlay with node displacements
    ``d``, on the overlay's combinatorics."""
    import torch

    from layoutopt.energy.distortion import patch_distortion
    from layoutopt.energy.objective import ObjectiveWeights
    from layoutopt.overlay.positions import overlay_positions

    w = ObjectiveWeights()
    X = overlay_positions(emb, ov, torch.as_tensor(d, dtype=torch.float64))
    return float(patch_distortion(system, X, w.w_iso, w.w_area, w.min_side)[0])


@pytest.mark.parametrize("name,chi", [("sphere", 2), ("torus", 0)])
def test_real_embedding_passages(real_embeddings, name, chi):
    """(a) Invariants with snapped vertex passages; snapped vertices are the arcs' vertices."""
    import torch

    from layoutopt.overlay.positions import overlay_positions

    mesh, layout, emb = real_embeddings[name]
    p = emb.paths
    ov = build_overlay(emb)
    assert ov.is_valid, ov.reason
    assert (p.vertex >= 0).any()
    check_overlay(mesh, ov, emb.nodes, p.offsets, p.edges, p.t, chi=chi, vertex=p.vertex)
    np.testing.assert_array_equal(ov.patch_euler, np.ones(layout.num_patches))
    np.testing.assert_array_equal(ov.patch_loops, np.ones(layout.num_patches))
    assert_left_labels(ov, layout)
    assert ov.stats["snapped_crossings"] > 0 and ov.stats["vertex_passages"] > 0
    # every snapped target vertex lies on exactly one arc, passed through once
    on_arc = ov.arc_edges[ov.vkind[ov.arc_edges[:, 1]] == 0, 1]
    assert len(on_arc) == ov.stats["vertex_passages"] == len(np.unique(on_arc))
    # pieces along target edges are target-edge pieces of the overlay (ids below the inner ones),
    # and lie on an edge of their target face
    K1 = int((ov.vkind == 1).sum())
    along = np.flatnonzero(ov.arc_edge_id < mesh.num_edges + K1)
    assert len(along) == ov.stats["pieces_along_edges"]
    if name == "torus":
        assert len(along) > 0  # the meridian arcs run along mesh edges
    T = mesh.V[mesh.F[ov.arc_edge_face[along]]]  # (k, 3, 3) target triangles
    d_u = point_edge_distances(ov.V[ov.arc_edges[along, 0]], T)
    d_w = point_edge_distances(ov.V[ov.arc_edges[along, 1]], T)
    assert (np.maximum(d_u, d_w).min(axis=1) < 1e-12).all()
    # the objective's differentiable positions reproduce the overlay
    X = overlay_positions(emb, ov, torch.zeros((layout.num_nodes, 2), dtype=torch.float64))
    np.testing.assert_array_equal(X.numpy(), ov.V)


@pytest.mark.parametrize("name", ["sphere", "torus"])
def test_real_embedding_area_ratios(real_embeddings, name):
    """(b) Away from nodes that sit on target vertices or edges no sliver is left; unsnapped, the
    torus's passages leave mesh vertices 1e-11 from the arcs (area ratios about 1e-18)."""
    mesh, layout, emb = real_embeddings[name]
    p = emb.paths
    ov = build_overlay(emb)
    plain = overlay.build(mesh, layout, emb.nodes, p.offsets, p.edges, p.t)
    r, r_plain = area_ratios(mesh, ov), area_ratios(mesh, plain)
    away = ~near_degenerate_nodes(mesh, emb, ov)
    away_plain = ~near_degenerate_nodes(mesh, emb, plain)
    assert r[away].min() > 1e-10, r[away].min()
    assert ov.stats["tiny_faces"] == (r < overlay.TINY_AREA_RATIO).sum()
    if name == "torus":
        assert r_plain[away_plain].min() < 1e-15  # what the snapping removed
    # the smallest faces are 1e-9-scale geometry around nodes on target vertices
    assert ov.stats["min_area_ratio"] == pytest.approx(r.min(), rel=1e-9)


@pytest.mark.parametrize("name", ["sphere", "torus"])
def test_real_embedding_side_faces(real_embeddings, name):
    """Side faces are only left where a polygon of the arrangement is the triangle itself."""
    from layoutopt.energy.patch_system import PatchSystem

    mesh, layout, emb = real_embeddings[name]
    ov = build_overlay(emb)
    system = PatchSystem(
        ov.F, ov.patch_of_face, ov.corner_mask, ov.num_vertices, layout.num_patches
    )
    side = np.sort(system.side_faces)
    np.testing.assert_array_equal(side, side_faces(ov, layout))
    assert len(side) == ov.stats["side_faces"]
    if name == "sphere":
        assert len(side) == 0
    # every edge of a remaining side face is an arc edge or on its target face's boundary:
    # the face is a whole polygon of the arrangement, no triangulation avoids it
    K1 = int((ov.vkind == 1).sum())
    fe = ov.face_edges[side]
    assert (np.isin(fe, ov.arc_edge_id) | (fe < mesh.num_edges + K1)).all()
    assert (np.isin(fe, ov.arc_edge_id).sum(axis=1) >= 2).all()


def test_real_embedding_energy(real_embeddings):
    """(c) O(1) distortion with passages snapped (about 0.6 per patch on the sphere, 1.6 on the
    torus with its nodes off the mesh edges); unsnapped, the torus's is about 4e9."""
    from layoutopt.energy.objective import Objective, ObjectiveWeights
    from layoutopt.energy.patch_system import PatchSystem

    mesh, layout, emb = real_embeddings["sphere"]
    ev = Objective(mesh, ObjectiveWeights(w_align=0.0, w_corner=0.0)).evaluate(emb, grad=False)
    assert ev.valid, ev.reason
    assert 1 < ev.energy < 2 * layout.num_patches, ev.energy

    mesh, layout, emb = real_embeddings["torus"]
    moved = pushed_inside(emb)
    ev = Objective(mesh, ObjectiveWeights(w_align=0.0, w_corner=0.0)).evaluate(moved, grad=False)
    assert ev.valid, ev.reason
    assert 1 < ev.energy < 2 * layout.num_patches, ev.energy
    p = moved.paths
    plain = overlay.build(mesh, layout, moved.nodes, p.offsets, p.edges, p.t)
    system = PatchSystem(plain.F, plain.patch_of_face, plain.corner_mask, plain.num_vertices)
    assert distortion_at(moved, plain, system, np.zeros((layout.num_nodes, 2))) > 1e6


def test_real_embedding_energy_torus(real_embeddings):
    """Nodes 1e-9 from a mesh edge whose arc then runs along that edge leave a needle with a
    180-degree angle: its cotangent weight (-1e8) pins an interior vertex to the patch boundary
    (E about 2.8e5). ``embed_cage`` keeps nodes NODE_MARGIN inside their faces, which avoids it."""
    from layoutopt.embedding.embedding import embed_cage
    from layoutopt.energy.objective import Objective, ObjectiveWeights
    from layoutopt.layout.init.procedural import torus_grid_cage

    mesh, layout, tight = real_embeddings["torus"]
    assert (
        Objective(mesh, ObjectiveWeights(w_align=0.0, w_corner=0.0))
        .evaluate(tight, grad=False)
        .energy
        > 1e4
    )
    Vc, polys = torus_grid_cage(4, 3, samples_per_arc=2)
    layout, emb = embed_cage(mesh, Vc, polys, transform=False)
    ev = Objective(mesh, ObjectiveWeights(w_align=0.0, w_corner=0.0)).evaluate(emb, grad=False)
    assert ev.valid and ev.energy < 2 * layout.num_patches, ev.energy


def check_fd(emb, ov, grad, picks, h=1e-6, resolvable_only=False):
    """Central differences of the distortion on the overlay's own combinatorics against ``grad``
    at ``picks`` ((node, component) pairs); returns the number of comparisons made.

    With ``resolvable_only`` a pair is compared only where the differences at ``h`` and ``2 h``
    agree to 1e-6 (the energy is smooth at that scale): 1e-9-scale geometry around nodes on target
    vertices makes the evaluation noisy (about 1e-11 relative) for some nodes.
    """
    from layoutopt.energy.patch_system import PatchSystem

    system = PatchSystem(ov.F, ov.patch_of_face, ov.corner_mask, ov.num_vertices)
    d0 = np.zeros((emb.layout.num_nodes, 2))

    def fd(i, j, step):
        d = d0.copy()
        d[i, j] = step
        return (distortion_at(emb, ov, system, d) - distortion_at(emb, ov, system, -d)) / (2 * step)

    checked = 0
    for i, j in picks:
        f1 = fd(i, j, h)
        if resolvable_only:
            f2 = fd(i, j, 2 * h)
            if abs(f1 - f2) > 1e-6 * max(abs(f1), abs(f2)) + 1e-9:
                continue
        g = grad[i, j]
        assert abs(f1 - g) <= 1e-5 * max(abs(g), abs(f1)) + 1e-8, (i, j, f1, g)
        checked += 1
    return checked


def test_real_embedding_gradient_sphere(real_embeddings):
    """(d) The gradient w.r.t. node tangent displacements against central differences on the same
    overlay, where the differences resolve it (13 of the 31 components tried at h = 1e-6)."""
    from layoutopt.energy.objective import Objective, ObjectiveWeights

    mesh, layout, emb = real_embeddings["sphere"]
    ev = Objective(mesh, ObjectiveWeights(w_align=0.0, w_corner=0.0)).evaluate(emb)
    assert ev.valid, ev.reason
    ov = build_overlay(emb)
    picks = [(i, 0) for i in range(0, layout.num_nodes, 4)]
    assert check_fd(emb, ov, ev.grad, picks, resolvable_only=True) >= 4


def test_real_embedding_gradient_torus(real_embeddings):
    """(d) On the torus with its nodes 1e-4 inside their faces (passages and pieces along edges
    remain), at the nodes of patches without a node on a mesh edge: there the energy is
    well-conditioned. (As initialized, needles with cotangent weights of -1e8 make it noisy at
    1e-6 relative: no step size resolves it.)"""
    from layoutopt.energy.objective import Objective, ObjectiveWeights

    mesh, layout, emb0 = real_embeddings["torus"]
    emb = pushed_inside(emb0)
    ev = Objective(mesh, ObjectiveWeights(w_align=0.0, w_corner=0.0)).evaluate(emb)
    assert ev.valid, ev.reason
    ov = build_overlay(emb)
    assert ov.stats["vertex_passages"] > 0 and ov.stats["pieces_along_edges"] > 0
    degenerate = emb0.nodes.bary.min(axis=1) < DEGENERATE_BARY
    clean = np.array(
        [not any(degenerate[layout.arcs[a]].any() for a, _ in cyc) for cyc in layout.patches]
    )
    sides = layout.segment_sides()
    ok = np.ones(layout.num_nodes, bool)
    for s, (a, b) in enumerate(layout.segments):
        if not clean[sides[s]].all():
            ok[a] = ok[b] = False
    nodes = np.flatnonzero(ok)[:4]
    assert len(nodes) == 4
    assert check_fd(emb, ov, ev.grad, [(i, j) for i in nodes for j in range(2)]) == 8


def test_touching_arcs_are_invalid(real_embeddings):
    """A second arc through a snapped vertex touches the first there."""
    mesh, layout, emb = real_embeddings["torus"]
    p = emb.paths
    ov = build_overlay(emb)
    snapped = np.setdiff1d(np.flatnonzero(p.vertex >= 0), ov.vref[ov.vkind == 1])
    arc = layout.segment_arc
    # a crossing of another arc on an edge at a snapped vertex, flagged as a passage there too
    # (the geometry is not changed: the reason comes before any tessellation check)
    v, s1, k = next(
        (int(p.vertex[k0]), int(p.segment[k0]), int(k))
        for k0 in snapped
        for k in np.flatnonzero(p.vertex < 0)
        if p.vertex[k0] in mesh.E[p.edges[k]]
        and arc[p.segment[k]] != arc[p.segment[k0]]
        # not next to a node (runs of two segments of one node at its vertex stay crossings)
        and p.offsets[p.segment[k]] < k < p.offsets[p.segment[k] + 1] - 1
    )
    vertex = p.vertex.copy()
    vertex[k] = v
    bad = overlay.build(mesh, layout, emb.nodes, p.offsets, p.edges, p.t, vertex=vertex)
    lo, hi = sorted((s1, int(p.segment[k])))
    assert bad.reason == (
        f"arcs touch: segments {lo} (arc {arc[lo]}) and {hi} (arc {arc[hi]}) both pass through "
        f"target vertex {v}"
    )


def test_nodes_on_target_vertices_keep_their_passages_as_crossings():
    """Grid corners on torus vertices: several segments of a corner start with a passage at its
    vertex; snapped, their first pieces would coincide, so they stay crossings."""
    from layoutopt.layout.init.procedural import torus_grid_cage

    mesh = TriMesh(*shapes.torus(48, 24))
    Vc, polys = torus_grid_cage(4, 3, samples_per_arc=2)
    layout, emb = tight_embedding(mesh, Vc, polys)
    p = emb.paths
    ov = build_overlay(emb)
    assert ov.is_valid, ov.reason
    assert ov.stats["passages_at_nodes"] > 0
    check_overlay(mesh, ov, emb.nodes, p.offsets, p.edges, p.t, chi=0, vertex=p.vertex)
    kept = ov.vref[ov.vkind == 1]
    flagged_kept = kept[p.vertex[kept] >= 0]
    assert len(flagged_kept) > 0
    # each such crossing belongs to a segment that starts or ends at a node on its vertex
    seg = layout.segments[p.segment[flagged_kept]]
    b = emb.nodes.bary
    corner_v = mesh.F[emb.nodes.face, np.argmax(b, axis=1)]
    at_v = (1 - b.max(axis=1)) < DEGENERATE_BARY
    v = p.vertex[flagged_kept]
    assert (((corner_v[seg] == v[:, None]) & at_v[seg]).any(axis=1)).all()
