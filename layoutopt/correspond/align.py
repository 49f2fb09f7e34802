"""Bring one surface into another's frame (paper Section 7.6: a common layout on two surfaces).

Both surfaces come normalized (unit area, area centroid at the origin: Section 7), so what is left
is a similarity ``x -> s R x + t`` with ``s`` near 1. Two ways to find it:

* **Principal axes plus ICP.** The area-weighted principal axes of both surfaces give a rotation
  up to the order and signs of the axes; every *proper* candidate (24: the rotations among the
  signed permutations) is refined by iterative closest points with a symmetric error (points of
  B to their closest points on A and back, Umeyama's similarity per step), and the candidate with
  the smallest final error wins. Only rotations are tried, never reflections: a mirror of a
  bilateral shape (a human's left and right swapped) would fit as well as the right answer and
  turn every patch inside out.
* **A given rotation** (the identity, for files that share their up and forward directions) is
  refined by ICP alone.
* **Landmarks.** Vertex-index pairs ``(i_A, i_B)`` (at least 3, not collinear) give the similarity
  directly (Umeyama); ICP then refines it, with the landmark pairs kept in every step so that the
  refinement cannot slide away from them.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from layoutopt.errors import LayoutoptError
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import locate

#: Points sampled per surface for ICP (area-weighted over the faces, fixed seed).
ICP_SAMPLES = 4000
#: ICP steps per candidate rotation, and for the refinement of the winner.
ICP_STEPS = 15
REFINE_STEPS = 40
#: Weight of each landmark pair against one ICP sample pair (the samples' weights sum to 1 per
#: direction; a landmark counts like this share of all of them).
LANDMARK_WEIGHT = 0.02


@dataclass(frozen=True)
class Alignment:
    """The similarity ``x -> scale * x @ R.T + shift`` that takes surface B into A's frame.

    Attributes
    ----------
    R : (3, 3) float64
        Proper rotation.
    scale : float
    shift : (3,) float64
    error : float
        Root-mean-square of the symmetric closest-point distances after alignment, relative to
        the square root of A's area.
    method : str
        ``"principal axes + ICP"`` or ``"landmarks + ICP"``.
    """

    R: np.ndarray
    scale: float
    shift: np.ndarray
    error: float = 0.0
    method: str = ""

    def apply(self, X: np.ndarray) -> np.ndarray:
        """``(k, 3)`` points of B's frame in A's frame."""
        return self.scale * np.asarray(X, dtype=np.float64) @ self.R.T + self.shift

    def invert(self, X: np.ndarray) -> np.ndarray:
        """``(k, 3)`` points of A's frame in B's frame."""
        return (np.asarray(X, dtype=np.float64) - self.shift) @ self.R / self.scale


def align_surfaces(
    mesh_a: TriMesh,
    mesh_b: TriMesh,
    landmarks: np.ndarray | None = None,
    seed: int = 0,
    rotation: np.ndarray | None = None,
) -> Alignment:
    """The similarity that takes ``mesh_b`` into ``mesh_a``'s frame (see the module docstring).

    Parameters
    ----------
    mesh_a, mesh_b : TriMesh
        The two surfaces, each normalized.
    landmarks : (k, 2) int array, optional
        Vertex pairs ``(vertex of A, vertex of B)`` that correspond; at least 3, not collinear.
    seed : int
        Seed of the ICP samples.
    rotation : (3, 3) array, optional
        Start ICP from this rotation instead of trying the principal-axes candidates: the
        identity when both files share an up and a forward direction but the shapes differ
        too much for the best-fitting candidate to be the right one (a sitting teddy and a
        koala on all fours). Ignored with ``landmarks``.

    Returns
    -------
    Alignment

    Raises
    ------
    LayoutoptError
        Landmarks out of range, fewer than 3, or collinear.

    Examples
    --------
    >>> al = align_surfaces(man, woman)
    >>> woman_in_man_frame = al.apply(woman.V)
    """
    rng = np.random.default_rng(seed)
    Pa, Pb = _samples(mesh_a, rng), _samples(mesh_b, rng)
    size = np.sqrt(mesh_a.total_area)
    if landmarks is not None:
        La, Lb = _landmark_points(mesh_a, mesh_b, landmarks)
        s, R, t = _umeyama(Lb, La, np.ones(len(La)))
        s, R, t, err = _icp(mesh_a, mesh_b, Pa, Pb, (s, R, t), REFINE_STEPS, (La, Lb))
        return Alignment(R, s, t, err / size, "landmarks + ICP")
    best = None
    candidates = _axis_candidates(mesh_a, mesh_b) if rotation is None else [np.asarray(rotation)]
    for R0 in candidates:
        start = (1.0, R0, np.zeros(3))
        found = _icp(mesh_a, mesh_b, Pa, Pb, start, ICP_STEPS)
        if best is None or found[3] < best[3]:
            best = found
    s, R, t, err = _icp(mesh_a, mesh_b, Pa, Pb, best[:3], REFINE_STEPS)
    method = "principal axes + ICP" if rotation is None else "given rotation + ICP"
    return Alignment(R, s, t, err / size, method)


def area_samples(
    mesh: TriMesh, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points spread over the surface by area: ``(count,)`` faces and ``(count, 3)``
    barycentric coordinates, uniform in each face."""
    f = rng.choice(mesh.num_faces, count, p=mesh.face_areas / mesh.total_area)
    r = rng.random((count, 2))
    flip = r.sum(1) > 1
    r[flip] = 1 - r[flip]
    return f, np.column_stack([1 - r.sum(1), r])


def _samples(mesh: TriMesh, rng: np.random.Generator) -> np.ndarray:
    """``(ICP_SAMPLES, 3)`` points spread over the surface by area."""
    f, b = area_samples(mesh, ICP_SAMPLES, rng)
    T = mesh.V[mesh.F[f]]
    return T[:, 0] + b[:, 1:2] * (T[:, 1] - T[:, 0]) + b[:, 2:] * (T[:, 2] - T[:, 0])


def _principal_axes(mesh: TriMesh) -> np.ndarray:
    """(3, 3) columns: the area-weighted principal axes of the face centroids, largest first."""
    C = mesh.face_centroids
    w = mesh.face_areas / mesh.total_area
    mu = w @ C
    cov = (C - mu).T @ ((C - mu) * w[:, None])
    _, vecs = np.linalg.eigh(cov)
    return vecs[:, ::-1]


def _axis_candidates(mesh_a: TriMesh, mesh_b: TriMesh) -> list[np.ndarray]:
    """The 24 proper rotations taking B's principal frame onto A's up to axis order and sign."""
    Ea, Eb = _principal_axes(mesh_a), _principal_axes(mesh_b)
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            M = np.zeros((3, 3))
            M[np.arange(3), perm] = signs
            R = Ea @ M @ Eb.T
            if np.linalg.det(R) > 0:
                out.append(R)
    return out


def _umeyama(X: np.ndarray, Y: np.ndarray, w: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Weighted similarity ``(s, R, t)`` minimizing ``sum w |s R x + t - y|^2`` (Umeyama 1991)."""
    w = w / w.sum()
    mx, my = w @ X, w @ Y
    Xc, Yc = X - mx, Y - my
    H = (Yc * w[:, None]).T @ Xc
    U, S, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    R = U @ D @ Vt
    var = float(w @ (Xc * Xc).sum(1))
    s = float(np.trace(np.diag(S) @ D) / var) if var > 0 else 1.0
    return s, R, my - s * R @ mx


def _icp(
    mesh_a: TriMesh,
    mesh_b: TriMesh,
    Pa: np.ndarray,
    Pb: np.ndarray,
    start: tuple[float, np.ndarray, np.ndarray],
    steps: int,
    pinned: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[float, np.ndarray, np.ndarray, float]:
    """Symmetric point-to-surface ICP from ``start``; returns ``(s, R, t, rms error)``.

    Each step pairs B's samples (moved) with their closest points on A and A's samples with
    their closest points on B (moved), and solves for the similarity of all pairs at once.
    """
    s, R, t = start
    n = len(Pa) + len(Pb)
    err = np.inf
    for _ in range(steps + 1):
        Xb = s * Pb @ R.T + t
        qa, da = locate(mesh_a, Xb)
        # A's samples against B: move them into B's frame, find the closest points, move back.
        qb, db = locate(mesh_b, ((Pa - t) @ R) / s)
        err = float(np.sqrt((np.sum(da**2) + np.sum((s * db) ** 2)) / n))
        src = np.concatenate([Pb, qb.positions(mesh_b)])
        dst = np.concatenate([qa.positions(mesh_a), Pa])
        w = np.full(n, 1.0 / n)
        if pinned is not None:
            La, Lb = pinned
            src = np.concatenate([src, Lb])
            dst = np.concatenate([dst, La])
            w = np.concatenate([w, np.full(len(La), LANDMARK_WEIGHT)])
        s, R, t = _umeyama(src, dst, w)
    return s, R, t, err


def _landmark_points(
    mesh_a: TriMesh, mesh_b: TriMesh, landmarks: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the landmark pairs on A and B, after checking them."""
    L = np.asarray(landmarks)
    if L.ndim != 2 or L.shape[1] != 2 or len(L) < 3:
        raise LayoutoptError(f"landmarks must be at least 3 vertex pairs, got shape {L.shape}")
    for col, mesh, name in ((0, mesh_a, "A"), (1, mesh_b, "B")):
        bad = (L[:, col] < 0) | (L[:, col] >= mesh.num_vertices)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise LayoutoptError(
                f"landmark {i}: vertex {int(L[i, col])} is outside surface {name} "
                f"({mesh.num_vertices} vertices)"
            )
    La, Lb = mesh_a.V[L[:, 0]], mesh_b.V[L[:, 1]]
    for P, name in ((La, "A"), (Lb, "B")):
        sv = np.linalg.svd(P - P.mean(0), compute_uv=False)
        if sv[1] <= 1e-6 * max(sv[0], 1e-300):
            raise LayoutoptError(f"the landmarks on surface {name} are collinear")
    return La, Lb
