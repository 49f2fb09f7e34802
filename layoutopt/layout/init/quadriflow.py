"""Coarse quad layouts from QuadriFlow (``pyquadriflow``, MIT): faces become patches.

QuadriFlow (Huang et al. 2018) turns a triangle mesh into a pure-quad mesh with about a requested
number of faces. Run coarsely (100 to 300 faces) its quads make a good initial layout: each quad is
a patch, each vertex a corner. Its face count falls short of the request, by tens of percent
(``docs/measurements.md``), and varies with the seed, so :func:`quadriflow_cage` corrects
the request from the counts it got and runs again (a run is cheap at these sizes).

A vertex of valence 2 in the quad mesh would be an arc sample of the cage, not a corner, and the
patches next to it would have three corners; runs producing one are rejected and retried with
another seed, like runs that fail or change the topology.

QuadriFlow meshes closed surfaces only (its output of an open mesh closes the holes, with or
without pyQuadriFlow's ``flag_preserve_boundary``: no boundary edge left on the open hand). For a
surface with boundary each boundary loop is capped by a fan around its centroid, the capped surface
is quad meshed, and the quads whose centres lie closest to a cap are dropped: the open cage left
has the surface's boundary loops, its boundary vertices near the surface's, which
:func:`~layoutopt.layout.cage.project_cage` snaps onto them (paper, Appendix B). Runs whose cage
does not have the surface's boundary loops, or has a boundary vertex too far from the surface
boundary to snap, are retried like the others. On an open hand the fingers get corners only
from a few hundred patches; with fewer some fingers lie inside one patch
(``docs/measurements.md``).

Coarse QuadriFlow meshes bridge features thinner than a patch: on pymeshlab's bunny the ears get
no corner at the patch counts of a layout (they end up inside patches at their base). The
topology stays right, but such a start is far from a good embedding;
:func:`~layoutopt.layout.cage.cage_deviation` measures it (figures:
``docs/measurements.md``), and :mod:`~layoutopt.layout.init.auto` keeps such features.
"""

from __future__ import annotations

import numpy as np

from layoutopt.errors import LayoutError
from layoutopt.layout.cage import BOUNDARY_SNAP_TOLERANCE, check_cage, open_layout
from layoutopt.surface.boundary import boundary_of
from layoutopt.surface.mesh import TriMesh

#: Relative patch-count error at which :func:`quadriflow_cage` stops correcting the request.
ACCEPT_TOLERANCE = 0.08


def quadriflow_cage(
    V: np.ndarray,
    F: np.ndarray,
    target_patches: int,
    seed: int = 0,
    max_runs: int = 8,
    name: str = "mesh",
    cap: bool = False,
    sharp: bool = False,
) -> tuple[np.ndarray, list[list[int]]]:
    """Quad layout from a coarse QuadriFlow remesh of a closed surface (or, with ``cap``, of an
    open one with its holes capped; see the module docstring).

    Parameters
    ----------
    V : (n, 3) array of float
        Surface vertices. QuadriFlow's time grows with the mesh: remesh large inputs to a few
        thousand faces first (:func:`layoutopt.surface.remesh.isotropic_remesh`).
    F : (m, 3) array of int
        Surface triangles, oriented outward.
    target_patches : int
        Requested number of quad patches.
    seed : int
        QuadriFlow seed of the first run; run ``i`` uses ``seed + i``.
    max_runs : int
        QuadriFlow runs at most. The run closest to ``target_patches`` is returned; runs stop
        early once within :data:`ACCEPT_TOLERANCE`.
    name : str
        Shown in error messages.
    cap : bool
        Accept a surface with boundary: cap its holes, drop the quads over the caps; the cage is
        open, with the surface's boundary loops. Without it such a surface is rejected.
    sharp : bool
        QuadriFlow's preserve-sharp flag (:func:`quadriflow_quads`).

    Returns
    -------
    Vc : (k, 3) float64
        Quad-mesh vertices (all corners), near the surface, in the coordinates of ``V``.
    polygons : list of list of int
        Quads, counter-clockwise seen from outside like ``F``.

    Raises
    ------
    LayoutError
        A surface with boundary without ``cap``, or no run produced a manifold pure-quad cage with
        the surface's genus and boundary loops (closed for a closed surface) and no valence-2
        vertex off the boundary; the message gives the last reason.

    Examples
    --------
    >>> Vc, polygons = quadriflow_cage(mesh.V, mesh.F, 150)
    >>> Vc, polygons = quadriflow_cage(hand.V, hand.F, 400, cap=True)  # open at the wrist
    >>> layout, emb = embed_cage(mesh, Vc, polygons, transform=False)
    """
    mesh = TriMesh(V, F, name=name)
    if mesh.boundary_loops and not cap:
        raise LayoutError(
            f"{name}: quadriflow_cage needs a closed surface, this one has boundary (cap=True "
            "caps its holes)"
        )
    if target_patches < 6:
        raise LayoutError(f"{name}: target_patches must be at least 6, got {target_patches}")
    request, best, reason, gains = int(target_patches), None, "no run", []
    for run in range(max_runs):
        try:
            Vc, polygons = quadriflow_quads(mesh, request, int(seed) + run, name, sharp)
            _refuse_samples(Vc, polygons, name, mesh.boundary_loops)
        except LayoutError as exc:
            reason = str(exc)
            continue
        err = abs(len(polygons) - target_patches) / target_patches
        if best is None or err < best[0]:
            best = (err, Vc, polygons)
        if err <= ACCEPT_TOLERANCE:
            break
        # The count follows the request only on average (it jumps between nearby requests or
        # seeds, docs/measurements.md), so correct with the median ratio seen so far and
        # change the seed each run.
        gains.append(len(polygons) / request)
        request = max(6, round(target_patches / float(np.median(gains))))
    if best is None:
        raise LayoutError(f"{reason} (after {max_runs} QuadriFlow runs)")
    return best[1], best[2]


def quadriflow_quads(
    mesh: TriMesh, quads: int, seed: int, name: str = "mesh", sharp: bool = False
) -> tuple[np.ndarray, list[list[int]]]:
    """One QuadriFlow run: a pure-quad mesh of about ``quads`` quads, checked and oriented.

    A surface with boundary is capped first (:func:`capped`) and the quads over the caps are
    dropped, so the result has the surface's boundary loops (see the module docstring).

    Parameters
    ----------
    mesh : TriMesh
    quads : int
        Requested quad count (QuadriFlow lands near it, not on it).
    seed : int
        QuadriFlow seed.
    name : str
        Shown in error messages.
    sharp : bool
        QuadriFlow's preserve-sharp flag: its edges follow the surface's creases.

    Returns
    -------
    Vq : (k, 3) float64
        Quad-mesh vertices near the surface, in the coordinates of ``mesh``.
    quads : list of list of int
        Quads, counter-clockwise seen from outside like the surface's faces. Vertices of
        valence 2 may occur (they are arc samples of the cage).

    Raises
    ------
    LayoutError
        QuadriFlow failed, or its mesh is not an oriented, manifold cage with the surface's genus
        and boundary loops (a boundary loop too far from the surface's to snap onto it included).
    """
    import igl
    from pyQuadriFlow import pyQuadriFlow

    Vq, Fq = capped(mesh) if mesh.boundary_loops else (mesh.V, mesh.F)
    try:
        # Flags: preserve sharp (on request), then off: preserve boundary, adaptive scale,
        # aggressive SAT, minimum-cost flow.
        flags = (bool(sharp),) + (False,) * 4
        out = pyQuadriFlow.pyquadriflow(int(quads), int(seed), Vq.tolist(), Fq.tolist(), *flags)
    except Exception as exc:  # the binding raises a bare Exception on internal errors
        raise LayoutError(f"{name}: QuadriFlow failed ({exc})") from None
    Q = np.asarray(out["faces"], dtype=np.int64).reshape(-1, 4)
    P = np.asarray(out["vertices"], dtype=np.float64).reshape(-1, 3)
    if len(Q) == 0:
        raise LayoutError(f"{name}: QuadriFlow returned no faces")
    if len(Fq) > mesh.num_faces:
        _, face, _ = igl.point_mesh_squared_distance(P[Q].mean(axis=1), Vq, Fq)
        Q = Q[face < mesh.num_faces]
    used = np.unique(Q)
    remap = -np.ones(len(P), np.int64)
    remap[used] = np.arange(len(used))
    Vc, Q = P[used], remap[Q]
    # Orientation: the quads' normals (cross product of the diagonals) against the normals of
    # the surface faces closest to the quads' centres, summed with area weights.
    C = Vc[Q]
    nq = np.cross(C[:, 2] - C[:, 0], C[:, 3] - C[:, 1])
    _, face, _ = igl.point_mesh_squared_distance(C.mean(axis=1), mesh.V, mesh.F)
    if np.einsum("ij,ij->", nq, mesh.face_normals[face]) < 0:
        Q = Q[:, ::-1]
    polygons = Q.tolist()
    check_cage(
        Vc,
        polygons,
        genus=mesh.genus,
        name=f"{name}: QuadriFlow cage",
        boundary_loops=mesh.boundary_loops or None,
    )
    if mesh.boundary_loops:
        _check_boundary_reach(mesh, Vc, polygons, name)
    return Vc, polygons


def _refuse_samples(
    Vc: np.ndarray, polygons: list[list[int]], name: str, boundary_loops: int
) -> None:
    """A QuadriFlow cage is a layout only without valence-2 vertices off its boundary (they would
    give patches of 3 corners; on the boundary they are corners)."""
    samples = check_cage(Vc, polygons, boundary_loops=boundary_loops or None)["samples"]
    if samples:
        raise LayoutError(
            f"{name}: QuadriFlow cage has {samples} vertices of valence 2 (patches with three "
            f"corners)"
        )


def capped(mesh: TriMesh) -> tuple[np.ndarray, np.ndarray]:
    """The surface with every boundary loop closed by a fan of triangles around its centroid.

    Returns
    -------
    V : (n + L, 3) float64
        The mesh's vertices, then one centre per boundary loop.
    F : (m + nb, 3) int64
        The mesh's faces, then the caps' (oriented like the mesh), one per boundary edge.
    """
    bd = boundary_of(mesh)
    centres, caps = [], []
    for i in range(bd.num_loops):
        a, b = bd.loop_ptr[i], bd.loop_ptr[i + 1]
        centres.append(mesh.V[bd.start[a:b]].mean(axis=0))
        # the surface lies left of its boundary half-edges: the cap runs them backwards
        c = np.full(b - a, mesh.num_vertices + i)
        caps.append(np.stack([bd.end[a:b], bd.start[a:b], c], axis=1))
    return np.concatenate([mesh.V, centres]), np.concatenate([mesh.F, *caps])


def _check_boundary_reach(
    mesh: TriMesh, Vc: np.ndarray, polygons: list[list[int]], name: str
) -> None:
    """Every cage boundary vertex close enough to the surface boundary to snap onto it."""
    bd = boundary_of(mesh)
    for i, loop in enumerate(open_layout(len(Vc), polygons).boundary_loops):
        edge = float(np.linalg.norm(Vc[np.roll(loop, -1)] - Vc[loop], axis=1).mean())
        far = float(bd.distance(Vc[loop]).max())
        if far > BOUNDARY_SNAP_TOLERANCE * edge:
            raise LayoutError(
                f"{name}: QuadriFlow cage boundary loop {i} passes {far:.3g} from the surface "
                f"boundary, more than {BOUNDARY_SNAP_TOLERANCE} times its mean edge {edge:.3g}"
            )
