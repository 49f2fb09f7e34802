"""Robustness of the repair (paper Section 7.1 "Noise", Appendix C; issue 23): randomly perturbed
starts on built-in shapes, each of which must end in a valid initial embedding without an
exception or a floating-point warning.

A start is a shape with vertex noise up to ``2x`` the mean edge length
(:func:`layoutopt.surface.shapes.noisy`) and a procedural cage rotated about a random axis and
with its corners moved by up to 0.6 of the mean arc chord (often past their neighbours,
:func:`layoutopt.layout.init.procedural.perturb_cage`), projected, a quarter of its corners
snapped onto edges, edge midpoints and vertices of their faces; invalid projections go to
:func:`layoutopt.start.initial.repaired` (the repair of
:func:`~layoutopt.start.initial.initial_embedding`), where every float warning is an error
(``warnings.simplefilter("error")``, ``np.errstate(all="raise")``).

Usage::

    python -m evaluation.repair_sweep [--per-shape 50] [--seed 0]

Prints one line per failure and the count of valid starts; exit status 1 if any failed.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.layout.init.procedural import cube_cage, perturb_cage, torus_grid_cage
from layoutopt.overlay.overlay import build_overlay
from layoutopt.start.initial import projected_start, repaired, thin_spacing
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints


@dataclass(frozen=True)
class Shape:
    """A closed built-in shape and a cage for it (in the shape's own coordinates)."""

    name: str
    surface: Callable[[], tuple[np.ndarray, np.ndarray]]
    cage: Callable[[np.ndarray], tuple[np.ndarray, list[list[int]]]]
    #: rotations about the axis of symmetry only (a torus grid rotated off its axis does not
    #: project onto the torus's handle the right way round)
    axis: np.ndarray | None = None


SHAPES = (
    Shape("sphere", lambda: shapes.icosphere(3), lambda V: cube_cage(k=2, fit_to=V)),
    Shape(
        "ellipsoid",
        lambda: (shapes.icosphere(3)[0] * [1.6, 1.0, 0.7], shapes.icosphere(3)[1]),
        lambda V: cube_cage(k=1, fit_to=V),
    ),
    Shape("rounded cube", lambda: shapes.rounded_cube(8), lambda V: cube_cage(k=2, fit_to=V)),
    Shape(
        "torus",
        lambda: shapes.torus(48, 24),
        lambda V: torus_grid_cage(6, 3),
        axis=np.array([0.0, 0.0, 1.0]),
    ),
)


def perturbed_start(shape: Shape, rng: np.random.Generator):
    """A noisy mesh of ``shape`` and the projection of its rotated, perturbed cage."""
    V, F = shape.surface()
    noise = rng.uniform(0.0, 2.0)
    Vc, polys = shape.cage(V)
    if shape.axis is None:
        R = Rotation.random(random_state=rng)
    else:
        R = Rotation.from_rotvec(shape.axis * rng.uniform(0, 2 * np.pi))
    X = perturb_cage(R.apply(Vc), polys, rng.uniform(0.0, 0.6), seed=int(rng.integers(1 << 31)))
    Vn, Fn = shapes.noisy(V, F, noise, seed=int(rng.integers(1 << 31)))
    mesh = TriMesh(Vn, Fn, name=f"{shape.name}, noise {noise:.2f}")
    _, emb = embed_cage(mesh, X, polys, transform=False)
    return mesh, snapped_corners(emb, rng), noise


#: Barycentrics a corner is snapped to (up to a permutation): a mesh edge's midpoint, a point of
#: a mesh edge, a mesh vertex, a point of the 1-to-4 subdivision's inner edge.
SNAPS = np.array([[0.5, 0.5, 0.0], [0.25, 0.75, 0.0], [1.0, 0.0, 0.0], [0.5, 0.25, 0.25]])


def snapped_corners(emb: Embedding, rng: np.random.Generator, share: float = 0.25) -> Embedding:
    """``emb`` with about ``share`` of its corners snapped onto a degenerate position of their
    face (:data:`SNAPS`): the cases that coincide with the routing mesh's own vertices and
    edges. Samples and sleeves stay."""
    corners = np.flatnonzero(emb.layout.is_corner)
    pick = corners[rng.uniform(size=len(corners)) < share]
    bary = emb.nodes.bary.copy()
    bary[pick] = SNAPS[rng.integers(len(SNAPS), size=len(pick))]
    for i in pick:
        bary[i] = np.roll(bary[i], int(rng.integers(3)))
    nodes = SurfacePoints(emb.nodes.face.copy(), bary)
    return Embedding(emb.mesh, emb.layout, nodes, emb.sleeves)


def checked_start(mesh: TriMesh, emb: Embedding) -> tuple[bool, bool, str, int]:
    """(projection valid, start valid, why not, warnings of the projection's check).

    The projection's check (:func:`~layoutopt.start.initial.projected_start`) runs the geodesic
    solver on the input, which warns on corners snapped onto mesh edges or vertices (its round
    limit): those
    warnings are counted, not failures of the repair. The repair
    (:func:`~layoutopt.start.initial.repaired`) and the check of its result run with every
    float warning an error.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        start = projected_start(mesh, emb)
    if start.projected_valid:
        return True, True, "", len(caught)
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        try:
            rep = repaired(start.embedding, thin_spacing(start.embedding))
            ok = build_overlay(rep).is_valid
            return False, ok, "" if ok else build_overlay(rep).reason, len(caught)
        except Exception as exc:  # counted and printed: the point of the sweep
            return False, False, f"{type(exc).__name__}: {exc}", len(caught)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-shape", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    total = valid = fixed = warned = 0
    for k, shape in enumerate(SHAPES):
        rng = np.random.default_rng([args.seed, k])
        for i in range(args.per_shape):
            mesh, emb, noise = perturbed_start(shape, rng)
            projected, ok, why, input_warnings = checked_start(mesh, emb)
            total += 1
            valid += ok
            fixed += ok and not projected
            warned += input_warnings > 0
            if not ok:
                print(f"FAIL {shape.name} #{i} (noise {noise:.2f}): {why}", flush=True)
    print(
        f"{valid} of {total} starts valid ({fixed} repaired); the projection's check warned on "
        f"{warned}"
    )
    return 0 if valid == total else 1


if __name__ == "__main__":
    raise SystemExit(main())
