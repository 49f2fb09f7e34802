"""The layout methods: a cage for a mesh by name (``layoutopt layout --method``, the pipeline's
``layout.method``).

:func:`make_layout` runs one method of :data:`METHODS` and returns a
:class:`~layoutopt.start.cage.Cage` in the mesh's own coordinates (``mesh.transform`` is its
frame), whatever frame the method works in: the automatic layout runs on the unit-area, centred
copy of the mesh, a quad mesh or a user's cage comes in the mesh file's coordinates, and each is
converted here, once.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import TYPE_CHECKING

from layoutopt.errors import LayoutError

if TYPE_CHECKING:
    from layoutopt.start.cage import Cage
    from layoutopt.surface.mesh import TriMesh


def _cage(*args, **kwargs) -> Cage:
    """A :class:`~layoutopt.start.cage.Cage`, imported when a method runs: the command line
    reads :data:`METHODS` to build its parser, and a refusal there should not pay for scipy."""
    from layoutopt.start.cage import Cage

    return Cage(*args, **kwargs)


def _quadriflow(mesh: TriMesh, patches: int | None = None, seed: int = 0) -> Cage:
    """A coarse QuadriFlow quad mesh of about ``patches`` quads (150 by default); an open
    surface's holes are capped for it and the quads over the caps dropped."""
    from layoutopt.layout.init import quadriflow_cage

    patches = 150 if patches is None else patches
    V, polygons = quadriflow_cage(
        mesh.V, mesh.F, patches, seed=seed, name=mesh.name, cap=mesh.boundary_loops > 0
    )
    return _cage(V, polygons, mesh.transform)


def _auto(
    mesh: TriMesh,
    patches: int | None = None,
    max_deviation: float | None = None,
    local_chords: bool = False,
    seed: int = 0,
    features: bool = True,
    feature_angle: float | None = None,
) -> Cage:
    """:func:`~layoutopt.layout.init.auto.auto_layout` with its ``check`` wired to
    :func:`~layoutopt.start.validate.cage_conflicts` (and ``local_chords``: T-junctions); with
    ``features`` (the default) its cage follows the creases detected above ``feature_angle``
    degrees (default :data:`~layoutopt.surface.features.FEATURE_ANGLE`) when the surface has
    some, and is the plain layout, bit for bit, when it has none."""
    from layoutopt.layout.init.auto import auto_layout
    from layoutopt.start.creases import CREASE_SNAP
    from layoutopt.start.validate import cage_conflicts
    from layoutopt.surface.creases import attach_creases
    from layoutopt.surface.features import FEATURE_ANGLE, detect_features

    # On the unit-area, centred surface, as the library's callers run it: the layout of a mesh
    # then does not depend on the units or the placement of its file.
    target = mesh.normalized()
    angle = FEATURE_ANGLE if feature_angle is None else feature_angle
    curves = detect_features(target, angle) if features else None
    # with creases the check is of the start a crease-constrained run gets (snapped onto them)
    graph = attach_creases(target, curves)
    curves = None if graph is None else curves
    snap = CREASE_SNAP if graph is not None else 0.0
    lay = auto_layout(
        target.V,
        target.F,
        patches=patches,
        max_deviation=max_deviation,
        seed=seed,
        check=lambda Vc, polys: cage_conflicts(target, Vc, polys, transform=False, snap=snap),
        local_chords=local_chords,
        name=mesh.name,
        features=curves,
    )
    valences = ", ".join(f"{c} of valence {v}" for v, c in lay.irregular_valence.items())
    note = (
        f"auto layout: {lay.num_patches} patches "
        f"(from {lay.counts['fine_quads']} QuadriFlow quads), "
        f"deviation {lay.deviation:.4f} of the diagonal (bound {lay.counts['max_deviation']:g}), "
        f"irregular corners: {valences or 'none'}"
        + ("" if lay.reached else "; the deviation bound stopped it above the patch target")
        + _crease_note(lay.counts)
    )
    if local_chords:
        c = lay.counts
        note += (
            f"; local chords: {c['merged']} pairs of quads merged ({len(lay.tjunctions)} "
            f"T-junctions), chords {c['chords'][0]} -> {c['chords'][1]}, largest chord "
            f"{c['largest_chord'][0]} -> {c['largest_chord'][1]} arcs"
        )
    V = mesh.transform.apply(target.transform.invert(lay.Vc))
    return _cage(V, lay.polygons, mesh.transform, lay.tjunctions, note=note)


def _crease_note(counts: dict) -> str:
    """The feature-curve part of the auto layout's note (empty without feature curves)."""
    if "corners_kept" not in counts:
        return ""
    return (
        f"; feature corners kept {counts['corners_kept']} of {counts['feature_corners']}, "
        f"{counts['crease_removals']} removals along creases"
    )


def _cube(mesh: TriMesh, k: int = 1) -> Cage:
    """A cube of ``k x k`` patches per side fitted to the mesh's bounding box."""
    from layoutopt.layout.init import cube_cage

    return _cage(*cube_cage(k=k, fit_to=mesh.V), mesh.transform)


def _torus_grid(mesh: TriMesh, k: int = 1) -> Cage:
    """A ``k x max(3, k // 2)`` grid on the built-in torus, in its file's coordinates."""
    from layoutopt.layout.init import torus_grid_cage

    V, polygons = torus_grid_cage(k, max(3, k // 2), samples_per_arc=1)
    return _cage(mesh.transform.apply(V), polygons, mesh.transform)


def _from_quads(
    mesh: TriMesh, path: str | Path, spacing: float | None = None, motorcycle: bool = False
) -> Cage:
    """The base complex (or, with ``motorcycle``, the motorcycle graph, with T-junctions) of the
    quad mesh in ``path`` (the mesh file's coordinates); arcs sampled every ``spacing``
    (unit-area units; every quad vertex kept by default)."""
    from layoutopt.errors import MeshError
    from layoutopt.io import read_obj_polygons
    from layoutopt.layout.chords import arc_chords, chord_equations
    from layoutopt.layout.init import layout_from_motorcycle, layout_from_quad_mesh
    from layoutopt.layout.layout import Layout
    from layoutopt.layout.quadmesh import check_fits_surface

    V, polys = read_obj_polygons(path, MeshError, "quad mesh")
    check_fits_surface(mesh.transform.apply(V), polys, mesh, name=str(path))
    # unit-area units to the file's, in which the quad mesh comes
    file_spacing = None if spacing is None else spacing / mesh.normalized().transform.scale
    make = layout_from_motorcycle if motorcycle else layout_from_quad_mesh
    ql = make(V, polys, spacing=file_spacing, name=str(path))
    layout = Layout(len(ql.Vc), ql.polygons, tjunctions=ql.tjunctions)
    chord, chords = arc_chords(layout)
    c = ql.counts
    valence = ", ".join(f"{k} of valence {v}" for v, k in ql.irregular_valence.items())
    extra = ""
    if motorcycle:
        equations = len(chord_equations(layout, chord, chords))
        extra = (
            f", {c['tjunctions']} T-junctions ({equations} side equations), "
            f"{c['thin_patches']} patches one quad wide"
        )
    note = (
        f"{path}: {c['quads']} quads, {c['irregular']} irregular vertices "
        f"({valence or 'none'}); layout: {c['corners']} corners, {c['arcs']} arcs, "
        f"{c['patches']} patches, {chords} chords{extra}"
    )
    V = mesh.transform.apply(ql.Vc)
    return _cage(V, ql.polygons, mesh.transform, ql.tjunctions, note)


def _file(mesh: TriMesh, path: str | Path) -> Cage:
    """A user's cage (polygon-cage OBJ or cage JSON, in the mesh file's coordinates)."""
    from layoutopt.start.cage import read_cage

    cage = read_cage(path)
    return _cage(cage.in_frame(mesh.transform), cage.polygons, mesh.transform, cage.tjunctions)


#: Layout methods by name: ``(mesh, **options) -> Cage``.
METHODS = {
    "auto": _auto,
    "quadriflow": _quadriflow,
    "cube": _cube,
    "torus_grid": _torus_grid,
    "from_quads": _from_quads,
    "file": _file,
}


def _parameters(method: str) -> list[inspect.Parameter]:
    if method not in METHODS:
        raise LayoutError(f"unknown layout method {method!r}; one of {', '.join(sorted(METHODS))}")
    return list(inspect.signature(METHODS[method]).parameters.values())[1:]


def method_options(method: str) -> list[str]:
    """The option names ``method`` takes (:func:`make_layout`'s ``options``; ``seed`` is
    :func:`make_layout`'s own)."""
    return [p.name for p in _parameters(method) if p.name != "seed"]


def make_layout(
    mesh: TriMesh, method: str = "auto", perturb: float = 0.0, seed: int = 0, **options
) -> Cage:
    """A layout cage for ``mesh`` made by ``method``, in ``mesh``'s coordinates.

    Parameters
    ----------
    mesh : TriMesh
        In any frame (a file's coordinates, or normalized); the cage comes in the same one.
    method : str
        One of :data:`METHODS`: ``auto`` (``patches``, ``max_deviation``, ``local_chords``,
        ``features``, ``feature_angle``: a fine QuadriFlow mesh simplified under a deviation
        bound, checked to embed validly, with ``local_chords`` pairs of quads merged with
        T-junctions, following the surface's creases unless ``features`` is off), ``quadriflow``
        (``patches``), ``cube`` and ``torus_grid`` (``k``), ``from_quads`` (``path`` of a quad
        mesh, ``spacing``, ``motorcycle``), ``file`` (``path`` of a cage OBJ or JSON).
    perturb : float
        Move the corners randomly by up to this fraction of the mean arc chord
        (:func:`~layoutopt.layout.init.perturb_cage`), with ``seed``.
    seed : int
        The method's random seed (``auto``, ``quadriflow``) and the perturbation's.
    **options
        The method's options (:func:`method_options`).

    Returns
    -------
    Cage
        ``frame`` is ``mesh.transform``; ``note`` tells the method's counts.

    Raises
    ------
    LayoutError
        An unknown method or option, or the method cannot make a layout.

    Examples
    --------
    >>> cage = make_layout(mesh, "auto", patches=120)
    >>> start = initial_embedding(mesh, cage)
    """
    names = method_options(method)
    unknown = sorted(set(options) - set(names))
    if unknown:
        raise LayoutError(
            f"layout method {method!r} takes no option {unknown[0]!r} "
            f"(its options: {', '.join(names) or 'none'})"
        )
    params = _parameters(method)
    missing = [p.name for p in params if p.default is p.empty and p.name not in options]
    if missing:
        raise LayoutError(f"layout method {method!r} needs the option {missing[0]!r}")
    if "seed" in (p.name for p in params):
        options["seed"] = seed
    cage = METHODS[method](mesh, **options)
    if perturb > 0:
        from layoutopt.layout.init import perturb_cage

        V = perturb_cage(cage.vertices, cage.polygons, perturb, seed)
        cage = _cage(V, cage.polygons, cage.frame, cage.tjunctions, cage.note)
    return cage
