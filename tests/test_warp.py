"""The non-rigid warp of A onto B before the projection of A's layout
(:mod:`layoutopt.correspond.warp`): on a stretched and bent copy with the same faces, the closest
points of A's warped vertices on B land near their true images (vertex ``i`` is vertex ``i``),
far nearer than after the similarity alone."""

import numpy as np
import pytest

from evaluation.deformed_pairs import asymmetric, bend, blob, unit_frame
from layoutopt.correspond.align import Alignment, align_surfaces
from layoutopt.correspond.warp import fit_warp
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import locate


def errors(a: TriMesh, b: TriMesh, to_b) -> np.ndarray:
    """Distance of the closest point on ``b`` of each of ``a``'s vertices moved by ``to_b`` to
    ``b``'s vertex of the same index, relative to the square root of ``b``'s area."""
    points, _ = locate(b, to_b(a.V))
    return np.linalg.norm(points.positions(b) - b.V, axis=1) / np.sqrt(b.total_area)


@pytest.fixture(scope="module")
def pair() -> tuple[TriMesh, TriMesh]:
    V, F = asymmetric(*blob(3))
    V = unit_frame(V)
    return TriMesh(V, F, name="a").normalized(), TriMesh(bend(V), F, name="b").normalized()


def test_warp_brings_the_closest_points_near_the_true_images(pair):
    a, b = pair
    al = Alignment(np.eye(3), 1.0, np.zeros(3))
    warp = fit_warp(a, b, al)
    rigid = np.percentile(errors(a, b, align_surfaces(a, b, rotation=np.eye(3)).invert), 95)
    warped = np.percentile(errors(a, b, warp.apply), 95)
    # measured: rigid 0.16, warped 0.04 (icosphere(3), RIDGE 1e-3)
    assert rigid > 0.1
    assert warped < 0.06 and warped < rigid / 2.5
    assert warp.error < 0.01  # the warped surface lies on B


def test_warp_of_a_surface_onto_itself_is_the_identity(pair):
    a, _ = pair
    warp = fit_warp(a, a, Alignment(np.eye(3), 1.0, np.zeros(3)))
    np.testing.assert_allclose(warp.apply(a.V), a.V, atol=1e-9)
