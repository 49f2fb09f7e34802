"""A smooth non-rigid warp of surface A onto surface B, for the projection of A's layout.

A similarity (:mod:`layoutopt.correspond.align`) brings the two surfaces together only up to
their difference in shape; where B is a stretched, bent or bulged A, the closest point on B of a
point of A slides along B by a good part of the deformation (the bunny stretched 1.5x along one
axis: the closest points of A's vertices land 0.09 of the square root of the area, p95, from
their true images). The projection of A's layout onto B (paper Section 7.6) then starts B's
embedding that far off, and B's own optimization does not bring it back: it knows nothing of
the correspondence beyond the layout.

The warp is a coarse-to-fine non-rigid ICP, in the spirit of Amberg et al. 2007 ("Optimal Step
Nonrigid ICP Algorithms for Surface Registration") with global polynomial maps and then a
radial-basis displacement field in place of their per-vertex affine maps. After the similarity,
A is mapped by a polynomial of its coordinates fitted by ICP, of degree 1 (an affine map: a
stretch), then 2 and 3 (a bend, a twist: ``x cos(kz) - y sin(kz)`` is ``x - kzy`` to second
order). A global map with few coefficients is what recovers a twist: the closest points see a
twist only in the small normal offsets of the twisted sides, which a local field fits as well by
sliding along the surface (the radial-basis levels alone left the rounded cube and the bunny,
twisted by 29 degrees at their ends, 0.065 and 0.061 of the square root of the area (p95) from
their true images; with the cubic stage 0.030 and 0.033). Then A is moved by
``d(x) = sum_k phi_k(x) w_k``, Gaussians ``phi_k`` of width ``sigma`` centred on a farthest-point
sample of A (spacing ``sigma / 2``), one set per level with ``sigma`` halving from level to
level. Each step pairs A's samples (warped) with their closest points on B and B's samples with
their closest points on warped A, drops pairs whose normals disagree (a thin part's far side),
and solves a ridge least-squares problem for the level's weights. The ridge keeps the field
smooth at the level's scale; the coarse levels capture a stretch or a bend, the fine ones a
bulge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from layoutopt.correspond.align import Alignment, area_samples
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import locate

#: Gaussian widths of the levels, relative to the square root of A's area (the normalized
#: surfaces have unit area): from the size of a limb down to that of a bulge.
SIGMAS = (0.4, 0.2, 0.1)
#: Degrees of the polynomial maps fitted before the displacement levels, in turn.
POLY_DEGREES = (1, 2, 3)
#: ICP steps per level.
STEPS = 8
#: Samples per surface (area-weighted, fixed seed).
SAMPLES = 4000
#: Ridge weight, relative to the mean diagonal of the normal equations: small enough that the
#: field follows the closest points, large enough that centres with few samples stay still.
RIDGE = 1e-3
#: Pairs whose unit normals have a smaller dot product than this are dropped.
NORMAL_DOT = 0.5


@dataclass
class Warp:
    """A's frame to B's: the inverse of the alignment, then the displacement levels.

    Attributes
    ----------
    alignment : Alignment
        B's frame to A's.
    polynomial : (20, 3) float64
        The cubic map ``y -> monomials(y) @ polynomial`` after the alignment's inverse, in B's
        frame (monomials ``1, x, y, z, x^2, xy, ...``).
    levels : list of (centres (k, 3), sigma, weights (k, 3))
        Displacement levels, in B's frame.
    error : float
        Root-mean-square symmetric closest-point distance after the warp, relative to the
        square root of B's area.
    """

    alignment: Alignment
    polynomial: np.ndarray = field(default_factory=lambda: _identity_polynomial())
    levels: list[tuple[np.ndarray, float, np.ndarray]] = field(default_factory=list)
    error: float = 0.0

    def apply(self, X: np.ndarray) -> np.ndarray:
        """``(k, 3)`` points of A's frame, warped into B's frame."""
        Y = _monomials(self.alignment.invert(X), POLY_DEGREES[-1]) @ self.polynomial
        return Y + _displacement(Y, self.levels)


def fit_warp(mesh_a: TriMesh, mesh_b: TriMesh, alignment: Alignment, seed: int = 0) -> Warp:
    """The warp of ``mesh_a`` onto ``mesh_b`` (see the module docstring).

    Parameters
    ----------
    mesh_a, mesh_b : TriMesh
        The two surfaces, normalized.
    alignment : Alignment
        B's frame to A's (:func:`~layoutopt.correspond.align.align_surfaces`).
    seed : int
        Seed of the samples.

    Returns
    -------
    Warp

    Examples
    --------
    >>> warp = fit_warp(a, b, align_surfaces(a, b))
    >>> on_b, _ = locate(b, warp.apply(a.V))
    """
    rng = np.random.default_rng(seed)
    fa, ba = area_samples(mesh_a, SAMPLES, rng)
    fb, bb = area_samples(mesh_b, SAMPLES, rng)
    Va = alignment.invert(mesh_a.V)  # A in B's frame, not yet warped
    Pb = _points(mesh_b.V, mesh_b.F, fb, bb)
    nb = mesh_b.face_normals
    C = _identity_polynomial()
    for degree in POLY_DEGREES:
        n = _monomials(np.zeros((0, 3)), degree).shape[1]  # the columns of this degree's map
        for _ in range(STEPS):
            now = _monomials(Va, degree) @ C[:n]
            src, res, keep, _ = _pairs(mesh_a, mesh_b, now, Va, nb, fa, ba, fb, bb, Pb)
            S = _monomials(src[keep], degree)
            C[:n] = np.linalg.lstsq(S, S @ C[:n] + res[keep], rcond=None)[0]
    Va = _monomials(Va, POLY_DEGREES[-1]) @ C
    Pa = _points(Va, mesh_a.F, fa, ba)
    levels: list[tuple[np.ndarray, float, np.ndarray]] = []
    err = 0.0
    for sigma in SIGMAS:
        centres = _farthest_points(Pa, sigma / 2)
        weights = np.zeros_like(centres)
        for _ in range(STEPS):
            current = levels + [(centres, sigma, weights)]
            warped = Va + _displacement(Va, current)
            src, res, keep, err = _pairs(mesh_a, mesh_b, warped, Va, nb, fa, ba, fb, bb, Pb)
            Phi = _basis(src[keep], centres, sigma)
            G = Phi.T @ Phi
            G[np.diag_indices_from(G)] += RIDGE * max(np.trace(G) / len(G), 1e-300)
            weights = weights + np.linalg.solve(G, Phi.T @ res[keep])
        levels.append((centres, sigma, weights))
    return Warp(alignment, C, levels, err / np.sqrt(mesh_b.total_area))


def _pairs(mesh_a, mesh_b, warped_V, Va, nb, fa, ba, fb, bb, Pb):
    """The symmetric closest-point pairs of warped A and B: the points of unwarped A ``Va`` they
    sit at, ``(2 * SAMPLES, 3)``, their residuals (where the warp should take them, less where
    it does), the pairs whose normals agree, and the root-mean-square distance."""
    warped = TriMesh(warped_V, mesh_a.F, name="warped", validate=False)
    na = warped.face_normals
    Xa = _points(warped.V, mesh_a.F, fa, ba)
    qa, da = locate(mesh_b, Xa)
    qb, db = locate(warped, Pb)
    ub = _points(Va, mesh_a.F, qb.face, qb.bary)  # where B's partners sit on A, unwarped
    src = np.concatenate([_points(Va, mesh_a.F, fa, ba), ub])
    res = np.concatenate([qa.positions(mesh_b) - Xa, Pb - qb.positions(warped)])
    keep = np.concatenate(
        [
            np.einsum("ij,ij->i", na[fa], nb[qa.face]) >= NORMAL_DOT,
            np.einsum("ij,ij->i", na[qb.face], nb[fb]) >= NORMAL_DOT,
        ]
    )
    return src, res, keep, float(np.sqrt(np.mean(np.concatenate([da, db]) ** 2)))


def _points(V: np.ndarray, F: np.ndarray, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    return np.einsum("kj,kjd->kd", bary, V[F[face]])


def _farthest_points(P: np.ndarray, spacing: float) -> np.ndarray:
    """A subset of ``P`` with every point of ``P`` within ``spacing`` of it (greedy farthest
    points from ``P[0]``)."""
    chosen = [0]
    d = np.linalg.norm(P - P[0], axis=1)
    while d.max() > spacing:
        chosen.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(P - P[chosen[-1]], axis=1))
    return P[chosen]


def _basis(X: np.ndarray, centres: np.ndarray, sigma: float) -> np.ndarray:
    """``(k, m)`` Gaussians of width ``sigma`` at ``centres``, at the points ``X``."""
    d2 = (X * X).sum(1)[:, None] - 2 * X @ centres.T + (centres * centres).sum(1)[None, :]
    return np.exp(-np.maximum(d2, 0.0) / (2 * sigma * sigma))


def _displacement(X: np.ndarray, levels) -> np.ndarray:
    """``(k, 3)`` displacement of the points ``X`` by all ``levels``, in chunks (the basis of a
    long polyline would not fit in memory at once)."""
    out = np.zeros_like(X, dtype=np.float64)
    for centres, sigma, weights in levels:
        for i in range(0, len(X), 20000):
            out[i : i + 20000] += _basis(X[i : i + 20000], centres, sigma) @ weights
    return out


def _identity_polynomial() -> np.ndarray:
    """The coefficients of the identity map of degree ``POLY_DEGREES[-1]``."""
    C = np.zeros((_monomials(np.zeros((0, 3)), POLY_DEGREES[-1]).shape[1], 3))
    C[1:4] = np.eye(3)
    return C


def _monomials(Y: np.ndarray, degree: int) -> np.ndarray:
    """``(k, n)`` monomials of the coordinates up to ``degree``: 1, x, y, z, x^2, xy, ..."""
    cols = [np.ones(len(Y))]
    terms = [()]
    for d in range(1, degree + 1):
        terms = [
            t + (i,) for t in terms if len(t) == d - 1 for i in range(3) if not t or i >= t[-1]
        ]
        cols += [np.prod(Y[:, list(t)], axis=1) for t in terms]
    return np.column_stack(cols)
