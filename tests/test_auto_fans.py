"""Quad corners measured on the surface at feature corners (``layout/init/auto_fans.py``): the
fans of a cube's vertices, and :meth:`CreaseRules.wide_corners` on the box's own quads."""

import numpy as np
import pytest
from quad_cases import cube_quads
from test_features import triangulated

from layoutopt.layout.init.auto_creases import CreaseRules
from layoutopt.layout.init.auto_fans import vertex_fan
from layoutopt.layout.init.quadops import EditableQuadMesh
from layoutopt.surface.features import detect_features

N = 4


@pytest.fixture(scope="module")
def box():
    V, Q = cube_quads(N)
    mesh = triangulated(V, Q)
    return mesh, V, Q


def _at(mesh, x) -> int:
    return int(np.flatnonzero(np.linalg.norm(mesh.V - x, axis=1) < 1e-12)[0])


def test_a_vertex_fan_sums_the_corner_angles(box):
    mesh = box[0]
    for v in (_at(mesh, [0, 0, 0]), _at(mesh, [1, 0, 0]), _at(mesh, [1, 1, 0])):
        fan = vertex_fan(mesh, v, np.flatnonzero((mesh.F == v).any(axis=1)))
        assert fan.total == pytest.approx(mesh.angle_sums[v], abs=1e-12)
    assert fan.total == pytest.approx(2 * np.pi)


def test_corner_angles_at_a_cube_corner(box):
    mesh = box[0]
    v = _at(mesh, [0, 0, 0])
    fan = vertex_fan(mesh, v, np.flatnonzero((mesh.F == v).any(axis=1)))
    assert fan.total == pytest.approx(1.5 * np.pi)
    # on the bottom face z = 0, seen from below (outside): x then y is clockwise, so the
    # counter-clockwise corner from the y axis to the x axis is the face's 90 degrees, and the
    # reverse one the rest of the fan: the other two faces, 180 degrees
    ex, ey, ez = np.eye(3)
    assert fan.corner_angle(ex, ey) == pytest.approx(np.pi / 2)
    assert fan.corner_angle(ey, ex) == pytest.approx(np.pi)
    # a direction off the surface (out of the corner) counts as the closest surface direction
    assert fan.corner_angle(ex + ez, ey) == pytest.approx(3 * np.pi / 4)


def test_wide_corners_flags_folded_quads_only(box):
    mesh, V, Q = box
    rules = CreaseRules(mesh, detect_features(mesh), V, Q)
    em = EditableQuadMesh(rules.X, Q, T=rules.T)
    # the cube's quads: right angles at the cube's corners, which have three quads each
    assert not rules.wide_corners(em, Q).any()
    # reversed quads fold at every corner: the 24 at a cube corner are flagged
    at_corner = (rules.T[Q, 1] >= 0).any(axis=1)
    assert at_corner.sum() == 24
    assert np.array_equal(rules.wide_corners(em, Q[:, ::-1]), at_corner)
