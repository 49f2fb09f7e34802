"""Procedural layouts as polygon cages, and the cage utilities every initializer shares.

A cage is ``(Vc, polys)``: ``Vc (k, 3)`` float64 positions and ``polys`` a list of polygons (lists
of vertex indices), each polygon one layout patch, counter-clockwise seen from outside (oriented
like the target surface). Vertices of valence >= 3 are corners; valence-2 vertices are samples on
the arc between two corners. Positions are rough: the caller projects them onto the surface.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..errors import LayoutError
from ..shapes import cube_grid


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
    polys : list of list of int
        ``6 k^2`` patches, each ``4 (samples_per_arc + 1)`` vertices long, counter-clockwise seen
        from outside.
    """
    if k < 1 or samples_per_arc < 0:
        raise LayoutError(
            f"cube_cage: need k >= 1 and samples_per_arc >= 0, got {k}, {samples_per_arc}"
        )
    step = samples_per_arc + 1
    n = k * step
    L, ids = cube_grid(n)
    polys = []
    for side in range(6):
        for i in range(k):
            for j in range(k):
                polys.append(_cell_boundary(ids[side], i * step, j * step, step))
    Vc, polys = _compact(2.0 * L / n - 1.0, polys)
    if fit_to is not None:
        P = np.asarray(fit_to, dtype=np.float64)
        lo, hi = P.min(axis=0), P.max(axis=0)
        Vc = 0.5 * (lo + hi) + 0.5 * (hi - lo) * Vc
    return Vc, polys


def torus_grid_cage(
    n: int = 4,
    m: int = 4,
    major_radius: float = 1.0,
    minor_radius: float = 0.4,
    samples_per_arc: int = 0,
) -> tuple[np.ndarray, list[list[int]]]:
    """``n x m`` grid of quad patches on the torus of :func:`layoutopt.shapes.torus`.

    Parameters
    ----------
    n : int
        Patches around the major circle (the z axis), at least 3 so the layout graph is simple.
    m : int
        Patches around the tube, at least 3.
    major_radius, minor_radius : float
        Torus radii, as in :func:`layoutopt.shapes.torus`.
    samples_per_arc : int
        Valence-2 vertices evenly spaced (in angle) along every arc.

    Returns
    -------
    Vc : (c, 3) float64
        Points on the smooth torus; the corners have valence 4.
    polys : list of list of int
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
    polys = [_cell_boundary(ids, i * step, j * step, step) for i in range(n) for j in range(m)]
    U, W = np.meshgrid(
        2 * np.pi * np.arange(nu) / nu, 2 * np.pi * np.arange(nv) / nv, indexing="ij"
    )
    rho = major_radius + minor_radius * np.cos(W)
    P = np.stack([rho * np.cos(U), rho * np.sin(U), minor_radius * np.sin(W)], -1).reshape(-1, 3)
    return _compact(P, polys)


def perturb_cage(
    Vc: np.ndarray, polys: list[list[int]], amount: float, seed: int = 0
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
    polys : list of list of int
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
    arcs = cage_arcs(polys, len(Vc))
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


def cage_arcs(polys: list[list[int]], num_vertices: int) -> list[np.ndarray]:
    """Split a cage's edge graph into arcs: chains from corner to corner through valence-2 vertices.

    Parameters
    ----------
    polys : list of list of int
        Cage patches.
    num_vertices : int
        Number of cage vertices.

    Returns
    -------
    list of (l,) int64 arrays
        One chain per arc, corner ... corner, each arc once (in the direction of the first patch
        edge that reaches it).

    Raises
    ------
    LayoutError
        A loop of valence-2 vertices without a corner.
    """
    nbrs: list[set[int]] = [set() for _ in range(num_vertices)]
    for p in polys:
        for a, b in zip(p, p[1:] + p[:1]):
            nbrs[a].add(b)
            nbrs[b].add(a)
    valence = np.array([len(s) for s in nbrs])
    seen: set[tuple[int, int]] = set()
    arcs = []
    for c in np.flatnonzero(valence >= 3):
        for w in sorted(nbrs[c]):
            if (c, w) in seen:
                continue
            chain = [int(c), w]
            while valence[chain[-1]] == 2:
                nxt = next(x for x in nbrs[chain[-1]] if x != chain[-2])
                chain.append(nxt)
            seen.add((chain[0], chain[1]))
            seen.add((chain[-1], chain[-2]))
            arcs.append(np.array(chain, dtype=np.int64))
    on_arc = np.zeros(num_vertices, bool)
    for a in arcs:
        on_arc[a] = True
    loose = np.flatnonzero((valence == 2) & ~on_arc)
    if len(loose):
        raise LayoutError(
            f"cage vertex {int(loose[0])} lies on a loop of valence-2 vertices without a corner"
        )
    return arcs


def cage_deviation(V: np.ndarray, F: np.ndarray, Vc: np.ndarray, polys: list[list[int]]) -> float:
    """Largest distance from a surface vertex to the cage, relative to the surface's diagonal.

    A large value means a surface feature that no patch corner reaches, e.g. an ear that a
    coarse QuadriFlow mesh bridges at its base: the feature then lies inside one patch.

    Parameters
    ----------
    V : (n, 3) array of float
        Surface vertices.
    F : (m, 3) array of int
        Surface triangles.
    Vc : (c, 3) array of float
        Cage vertices.
    polys : list of list of int
        Cage patches (fan-triangulated for the distance).

    Returns
    -------
    float
        ``max_v dist(v, cage) / |bbox diagonal of V|``.
    """
    import igl

    V = np.asarray(V, dtype=np.float64)
    T = np.array([[p[0], p[i], p[i + 1]] for p in polys for i in range(1, len(p) - 1)], np.int64)
    d2, _, _ = igl.point_mesh_squared_distance(V, np.asarray(Vc, dtype=np.float64), T)
    return float(np.sqrt(d2.max()) / np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def check_cage(
    Vc: np.ndarray, polys: list[list[int]], genus: int | None = None, name: str = "cage"
) -> dict[str, int]:
    """Check that a cage is a closed, oriented, connected cell complex; count its parts.

    Parameters
    ----------
    Vc : (c, 3) array of float
        Cage vertices.
    polys : list of list of int
        Cage patches.
    genus : int, optional
        Required genus (the surface's).
    name : str
        Shown in error messages.

    Returns
    -------
    dict
        ``vertices``, ``edges``, ``faces``, ``euler`` (``V - E + F``), ``genus``, ``corners``,
        ``samples``, ``arcs``.

    Raises
    ------
    LayoutError
        Bad indices, short or self-touching polygons, unused vertices, an edge not shared by
        exactly two patches in opposite directions, a vertex with several fans, several components,
        a corner-free loop of samples, or a genus other than ``genus``.
    """
    Vc = np.asarray(Vc)
    nv = len(Vc)
    if Vc.ndim != 2 or Vc.shape[1] != 3:
        raise LayoutError(f"{name}: vertex array has shape {Vc.shape}, expected (k, 3)")
    half: dict[tuple[int, int], tuple[int, int]] = {}
    used = np.zeros(nv, bool)
    for f, p in enumerate(polys):
        if len(p) < 3 or len(set(p)) != len(p):
            raise LayoutError(f"{name}: patch {f} has {len(p)} vertices, {len(set(p))} distinct")
        if min(p) < 0 or max(p) >= nv:
            raise LayoutError(f"{name}: patch {f} references a vertex out of range")
        used[p] = True
        for i, (a, b) in enumerate(zip(p, p[1:] + p[:1])):
            if (a, b) in half:
                raise LayoutError(
                    f"{name}: edge ({a}, {b}) runs the same way in patches {half[(a, b)][0]} and "
                    f"{f} (inconsistent orientation or non-manifold)"
                )
            half[(a, b)] = (f, i)
    if not used.all():
        raise LayoutError(f"{name}: vertex {int(np.flatnonzero(~used)[0])} is in no patch")
    for a, b in half:
        if (b, a) not in half:
            raise LayoutError(f"{name}: edge ({a}, {b}) has one patch; a cage must be closed")
    # Around vertex v, the corner of patch f at v is followed by the corner of the patch across
    # f's edge leaving v; v is manifold when these steps visit all its corners in one cycle.
    corners_at = np.bincount([v for p in polys for v in p], minlength=nv)
    cycles = np.zeros(nv, np.int64)
    visited: set[tuple[int, int]] = set()
    for f, p in enumerate(polys):
        for i in range(len(p)):
            if (f, i) in visited:
                continue
            v = p[i]
            cycles[v] += 1
            g, j = f, i
            while (g, j) not in visited:
                visited.add((g, j))
                q = polys[g]
                g, j = half[(q[(j + 1) % len(q)], v)]
                j = (j + 1) % len(polys[g])
    if (cycles > 1).any():
        v = int(np.flatnonzero(cycles > 1)[0])
        raise LayoutError(f"{name}: vertex {v} is non-manifold ({int(cycles[v])} fans of patches)")
    edges = np.array([e for e in half if e[0] < e[1]], dtype=np.int64)
    A = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(nv, nv))
    ncomp, _ = connected_components(A, directed=False)
    if ncomp != 1:
        raise LayoutError(f"{name}: cage has {ncomp} connected components, expected 1")
    chi = nv - len(edges) + len(polys)
    g = (2 - chi) // 2
    if genus is not None and g != genus:
        raise LayoutError(
            f"{name}: cage has genus {g} (Euler characteristic {chi}), the surface {genus}"
        )
    arcs = cage_arcs(polys, nv)
    # In a closed manifold cage a vertex has as many patches as edges: that count is its valence.
    n_corners = int((corners_at >= 3).sum())
    return {
        "vertices": nv,
        "edges": len(edges),
        "faces": len(polys),
        "euler": chi,
        "genus": g,
        "corners": n_corners,
        "samples": nv - n_corners,
        "arcs": len(arcs),
    }


def _cell_boundary(ids: np.ndarray, u0: int, v0: int, step: int) -> list[int]:
    """Vertex ids around the grid cell ``[u0, u0 + step] x [v0, v0 + step]``: u+, v+, u-, v-."""
    r = np.arange(step)
    return [
        *ids[u0 + r, v0].tolist(),
        *ids[u0 + step, v0 + r].tolist(),
        *ids[u0 + step - r, v0 + step].tolist(),
        *ids[u0, v0 + step - r].tolist(),
    ]


def _compact(P: np.ndarray, polys: list[list[int]]) -> tuple[np.ndarray, list[list[int]]]:
    """Keep only the points the polygons use, renumbered in order of first use."""
    order = list(dict.fromkeys(v for p in polys for v in p))
    remap = {v: i for i, v in enumerate(order)}
    return np.asarray(P, dtype=np.float64)[order], [[remap[v] for v in p] for p in polys]
