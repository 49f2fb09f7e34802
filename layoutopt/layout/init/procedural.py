"""Procedural layouts as polygon cages (the format: :mod:`layoutopt.layout.cage`): cube layouts,
torus grids, grids on the built-in hemisphere and tube (open layouts), random perturbations of a
cage's corners, and the general layouts of the paper's Appendix B made from a cage: a face split
into two triangles, a corner cut off (pentagons and a triangle), a face split by an arc between
two T-junctions. Positions are rough: the caller projects them onto the surface."""

from __future__ import annotations

import numpy as np

from layoutopt.errors import LayoutError
from layoutopt.layout.cage import cage_arcs, compact_cage
from layoutopt.surface.shapes import cube_grid


def cube_cage(
    k: int = 1, samples_per_arc: int = 0, fit_to: np.ndarray | None = None
) -> tuple[np.ndarray, list[list[int]]]:
    """Cube layout: ``6 k^2`` quad patches, ``k x k`` per cube side.

    Parameters
    ----------
    k : int
        Patches per cube edge (``k = 1``: 8 corners of valence 3, 12 arcs, 6 patches).
    samples_per_arc : int
        Valence-2 vertices evenly spaced along every arc.
    fit_to : (n, 3) array of float, optional
        Vertices of a mesh; the cube is scaled and centred to their axis-aligned bounding box.
        Without it the cube is ``[-1, 1]^3``.

    Returns
    -------
    Vc : (c, 3) float64
        Cage vertices on the cube's surface.
    polygons : list of list of int
        ``6 k^2`` patches, each ``4 (samples_per_arc + 1)`` vertices long, counter-clockwise seen
        from outside.

    Examples
    --------
    >>> Vc, polygons = cube_cage(k=3, fit_to=mesh.V)  # 54 patches
    """
    if k < 1 or samples_per_arc < 0:
        raise LayoutError(
            f"cube_cage: need k >= 1 and samples_per_arc >= 0, got {k}, {samples_per_arc}"
        )
    step = samples_per_arc + 1
    n = k * step
    L, ids = cube_grid(n)
    polygons = []
    for side in range(6):
        for i in range(k):
            for j in range(k):
                polygons.append(_cell_boundary(ids[side], i * step, j * step, step))
    Vc, polygons = compact_cage(2.0 * L / n - 1.0, polygons)
    if fit_to is not None:
        P = np.asarray(fit_to, dtype=np.float64)
        lo, hi = P.min(axis=0), P.max(axis=0)
        Vc = 0.5 * (lo + hi) + 0.5 * (hi - lo) * Vc
    return Vc, polygons


def torus_grid_cage(
    n: int = 4,
    m: int = 4,
    major_radius: float = 1.0,
    minor_radius: float = 0.4,
    samples_per_arc: int = 0,
) -> tuple[np.ndarray, list[list[int]]]:
    """``n x m`` grid of quad patches on the torus of :func:`layoutopt.surface.shapes.torus`.

    Parameters
    ----------
    n : int
        Patches around the major circle (the z axis), at least 3 so the layout graph is simple.
    m : int
        Patches around the tube, at least 3.
    major_radius, minor_radius : float
        Torus radii, as in :func:`layoutopt.surface.shapes.torus`.
    samples_per_arc : int
        Valence-2 vertices evenly spaced (in angle) along every arc.

    Returns
    -------
    Vc : (c, 3) float64
        Points on the smooth torus; the corners have valence 4.
    polygons : list of list of int
        ``n m`` patches, counter-clockwise seen from outside.
    """
    if n < 3 or m < 3 or samples_per_arc < 0:
        raise LayoutError(
            f"torus_grid_cage: need n, m >= 3 (a simple layout graph) and samples_per_arc >= 0, "
            f"got n={n}, m={m}, samples_per_arc={samples_per_arc}"
        )
    step = samples_per_arc + 1
    nu, nv = n * step, m * step
    ids = np.arange(nu * nv).reshape(nu, nv)
    # Repeat the first row and column so cell boundaries can run past the seam.
    ids = np.concatenate([ids, ids[:1]], axis=0)
    ids = np.concatenate([ids, ids[:, :1]], axis=1)
    polygons = [_cell_boundary(ids, i * step, j * step, step) for i in range(n) for j in range(m)]
    U, W = np.meshgrid(
        2 * np.pi * np.arange(nu) / nu, 2 * np.pi * np.arange(nv) / nv, indexing="ij"
    )
    rho = major_radius + minor_radius * np.cos(W)
    P = np.stack([rho * np.cos(U), rho * np.sin(U), minor_radius * np.sin(W)], -1).reshape(-1, 3)
    return compact_cage(P, polygons)


def hemisphere_grid_cage(n: int = 2, radius: float = 1.0) -> tuple[np.ndarray, list[list[int]]]:
    """``n x n`` grid of quad patches covering the hemisphere of
    :func:`layoutopt.surface.shapes.hemisphere` (an open layout with one boundary loop).

    The square ``[-1, 1]^2`` is mapped onto the unit disk by the elliptical map
    ``(x sqrt(1 - y^2 / 2), y sqrt(1 - x^2 / 2))`` and the disk onto the hemisphere like the
    shape's mesh. The square's four corners become valence-2 corners on the equator.

    Returns
    -------
    Vc : ((n+1)^2, 3) float64
        Points on the smooth hemisphere; ``4 n`` of them on its boundary.
    polygons : list of list of int
        ``n^2`` patches, counter-clockwise seen from outside.
    """
    if n < 1:
        raise LayoutError(f"hemisphere_grid_cage: need n >= 1, got {n}")
    ids = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    polygons = [_cell_boundary(ids, i, j, 1) for i in range(n) for j in range(n)]
    X, Y = np.meshgrid(np.linspace(-1, 1, n + 1), np.linspace(-1, 1, n + 1), indexing="ij")
    x, y = (X * np.sqrt(1 - Y**2 / 2)).ravel(), (Y * np.sqrt(1 - X**2 / 2)).ravel()
    r = np.hypot(x, y)
    phi = 0.5 * np.pi * np.minimum(r, 1.0)
    scale = np.where(r > 0, np.sin(phi) / np.where(r > 0, r, 1.0), 0.0)
    return radius * np.column_stack([x * scale, y * scale, np.cos(phi)]), polygons


def tube_grid_cage(
    n: int = 4, m: int = 2, radius: float = 1.0, height: float = 2.0, waist: float = 0.3
) -> tuple[np.ndarray, list[list[int]]]:
    """``n x m`` grid of quad patches covering the tube of :func:`layoutopt.surface.shapes.tube`
    (an open layout with two boundary loops): ``n`` around the z axis, ``m`` along it.

    Returns
    -------
    Vc : (n (m+1), 3) float64
        Points on the smooth tube; the rings ``z = 0`` and ``z = height`` lie on its boundary.
    polygons : list of list of int
        ``n m`` patches, counter-clockwise seen from outside.
    """
    if n < 3 or m < 1:
        raise LayoutError(f"tube_grid_cage: need n >= 3 and m >= 1, got n={n}, m={m}")
    ids = np.arange(n * (m + 1)).reshape(n, m + 1)
    ids = np.concatenate([ids, ids[:1]], axis=0)  # repeat the first column past the seam
    polygons = [_cell_boundary(ids, i, j, 1) for i in range(n) for j in range(m)]
    U, Z = np.meshgrid(2 * np.pi * np.arange(n) / n, np.linspace(0, height, m + 1), indexing="ij")
    rho = radius * (1.0 - waist * np.sin(np.pi * Z / height))
    return np.stack([rho * np.cos(U), rho * np.sin(U), Z], -1).reshape(-1, 3), polygons


def perturb_cage(
    Vc: np.ndarray, polygons: list[list[int]], amount: float, seed: int = 0
) -> np.ndarray:
    """Move the corners randomly; arc samples follow their arc's two corners.

    Each corner moves by a vector drawn uniformly from a ball of radius ``amount`` times the mean
    corner-to-corner distance along arcs. A sample's displacement blends those of its arc's two
    ends by arc-length fraction, so arcs stay untangled chains. The displacement is in space; the
    projection onto the surface that follows removes its normal part.

    Parameters
    ----------
    Vc : (c, 3) array of float
        Cage vertices.
    polygons : list of list of int
        Cage patches.
    amount : float
        Radius of the corner displacements relative to the mean arc chord.
    seed : int
        Random seed.

    Returns
    -------
    (c, 3) float64
        Perturbed positions.
    """
    Vc = np.asarray(Vc, dtype=np.float64)
    arcs = cage_arcs(polygons, len(Vc))
    chord = np.mean([np.linalg.norm(Vc[a[-1]] - Vc[a[0]]) for a in arcs])
    rng = np.random.default_rng(seed)
    corners = np.unique([a[i] for a in arcs for i in (0, -1)])
    d = rng.normal(size=(len(corners), 3))
    d *= (
        amount * chord * rng.uniform(size=len(corners)) ** (1.0 / 3.0) / np.linalg.norm(d, axis=1)
    )[:, None]
    D = np.zeros_like(Vc)
    D[corners] = d
    for a in arcs:
        if len(a) > 2:
            s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Vc[a], axis=0), axis=1))])
            t = (s / s[-1])[1:-1, None]
            D[a[1:-1]] = (1.0 - t) * D[a[0]] + t * D[a[-1]]
    return Vc + D


def split_into_triangles(
    Vc: np.ndarray, polygons: list[list[int]], face: int = 0
) -> tuple[np.ndarray, list[list[int]]]:
    """Quad ``face = [a, b, c, d]`` of a cage becomes the triangles ``[a, b, c]`` and
    ``[a, c, d]`` (listed in its place).

    Examples
    --------
    >>> Vc, polygons = split_into_triangles(*cube_cage(fit_to=mesh.V))  # 5 quads, 2 triangles
    """
    if len(polygons[face]) != 4:
        raise LayoutError(
            f"split_into_triangles: face {face} has {len(polygons[face])} vertices, not 4"
        )
    a, b, c, d = polygons[face]
    return np.asarray(Vc, dtype=np.float64), [
        *polygons[:face],
        [a, b, c],
        [a, c, d],
        *polygons[face + 1 :],
    ]


def cut_corner(
    Vc: np.ndarray, polygons: list[list[int]], vertex: int = 0, t: float = 1.0 / 3.0
) -> tuple[np.ndarray, list[list[int]]]:
    """Cut a cage vertex off: a new vertex on each of its edges at ``t`` of the way, every face
    at it gains a side (a cube's become pentagons) and a new face closes the cut (a triangle at
    a valence-3 vertex). The vertex goes; the ids above it shift down by one.

    Examples
    --------
    >>> Vc, polygons = cut_corner(*cube_cage(fit_to=mesh.V))  # 3 quads, 3 pentagons, a triangle
    """
    X = [np.asarray(x, dtype=np.float64) for x in Vc]
    new: dict[int, int] = {}

    def on_edge(w: int) -> int:
        if w not in new:
            new[w] = len(X)
            X.append((1.0 - t) * X[vertex] + t * X[w])
        return new[w]

    out, back = [], {}
    for poly in polygons:
        if vertex not in poly:
            out.append(list(poly))
            continue
        i = poly.index(vertex)
        a, b = on_edge(poly[i - 1]), on_edge(poly[(i + 1) % len(poly)])
        out.append([*poly[:i], a, b, *poly[i + 1 :]])
        back[b] = a  # the closing face runs the other way along the cut
    cap = [next(iter(back))]
    while back[cap[-1]] != cap[0]:
        cap.append(back[cap[-1]])
    out.append(cap)
    keep = [i for i in range(len(X)) if i != vertex]
    remap = {old: i for i, old in enumerate(keep)}
    return np.array([X[i] for i in keep]), [[remap[v] for v in p] for p in out]


def split_with_tjunctions(
    Vc: np.ndarray, polygons: list[list[int]], face: int = 0
) -> tuple[np.ndarray, list[list[int]], dict[int, int]]:
    """Split quad ``face = [a, b, c, d]`` in two by an arc between the midpoints ``m1`` of
    ``a b`` and ``m2`` of ``c d``: ``[a, m1, m2, d]`` and ``[m1, b, c, m2]`` in its place. The
    faces across ``a b`` and ``c d`` go straight through the midpoints, T-junctions of theirs.

    Returns
    -------
    Vc, polygons
        The cage, ``m1`` and ``m2`` appended to the vertices.
    tjunctions : dict of int to int
        ``{m1: face across a b, m2: face across c d}``
        (:class:`~layoutopt.layout.layout.Layout`'s T-junction list).

    Examples
    --------
    >>> Vc, polygons, tj = split_with_tjunctions(*cube_cage(fit_to=mesh.V))
    >>> Layout(len(Vc), polygons, tjunctions=tj).is_quad.all()
    True
    """
    if len(polygons[face]) != 4:
        raise LayoutError(
            f"split_with_tjunctions: face {face} has {len(polygons[face])} vertices, not 4"
        )
    a, b, c, d = polygons[face]
    Vc = np.asarray(Vc, dtype=np.float64)
    m1, m2 = len(Vc), len(Vc) + 1
    Vc = np.vstack([Vc, 0.5 * (Vc[a] + Vc[b]), 0.5 * (Vc[c] + Vc[d])])
    out: list[list[int]] = []
    tjunctions: dict[int, int] = {}
    for i, poly in enumerate(polygons):
        if i == face:
            out += [[a, m1, m2, d], [m1, b, c, m2]]
            continue
        poly = list(poly)
        for (x, y), m in (((b, a), m1), ((d, c), m2)):
            n = len(poly)
            j = next((j for j in range(n) if (poly[j], poly[(j + 1) % n]) == (x, y)), None)
            if j is not None:
                poly.insert(j + 1, m)
                tjunctions[m] = len(out)
        out.append(poly)
    return Vc, out, tjunctions


def _cell_boundary(ids: np.ndarray, u0: int, v0: int, step: int) -> list[int]:
    """Vertex ids around the grid cell ``[u0, u0 + step] x [v0, v0 + step]``: u+, v+, u-, v-."""
    r = np.arange(step)
    return [
        *ids[u0 + r, v0].tolist(),
        *ids[u0 + step, v0 + r].tolist(),
        *ids[u0 + step - r, v0 + step].tolist(),
        *ids[u0, v0 + step - r].tolist(),
    ]
