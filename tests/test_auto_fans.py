"""Quad corners measured on the surface at crease points (``layout/init/auto_fans.py``): the fans
of a cube's corners and edges, and :meth:`CreaseRules.wide_corners` on the box's own quads."""

import numpy as np
import pytest
from quad_cases import cube_quads
from test_features import triangulated

from layoutopt.layout.init.auto_creases import CreaseRules
from layoutopt.layout.init.auto_fans import edge_fan, vertex_fan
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


def test_corner_angles_at_a_point_on_a_cube_edge(box):
    mesh = box[0]
    a, b = _at(mesh, [0, 0, 0]), _at(mesh, [1, 0, 0])
    e = int(np.flatnonzero((np.sort(mesh.E, axis=1) == sorted((a, b))).all(axis=1))[0])
    x = np.array([0.3, 0.0, 0.0])
    fan = edge_fan(mesh, e, x)
    assert fan.total == pytest.approx(2 * np.pi)
    ahead, behind = x + [1, 0, 0], x - [1, 0, 0]
    into_bottom, into_front = x + [0, 1, 0], x + [0, 0, 1]
    # each side of the crease is half the fan: a corner in one face, between the edge and the
    # face, is a right angle, and one reaching across the edge into the other face is wider
    # than 180 degrees one way round
    angles = sorted(fan.corner_angle(p, ahead) for p in (into_bottom, into_front))
    assert angles == pytest.approx([np.pi / 2, 3 * np.pi / 2])
    assert fan.corner_angle(behind, ahead) == pytest.approx(np.pi)
    assert fan.corner_angle(into_front, into_bottom) + fan.corner_angle(
        into_bottom, into_front
    ) == pytest.approx(2 * np.pi)


def test_wide_corners_flags_folded_quads_only(box):
    mesh, V, Q = box
    rules = CreaseRules(mesh, detect_features(mesh), V, Q)
    em = EditableQuadMesh(rules.X, Q, T=rules.T)
    # the cube's quads: right angles everywhere, at corners and curve vertices alike
    assert not rules.wide_corners(em, Q).any()
    # reversed quads fold at every corner: those with a tagged corner are flagged
    tagged = (rules.T[Q] >= 0).any(axis=(1, 2))
    assert np.array_equal(rules.wide_corners(em, Q[:, ::-1]), tagged)
    assert tagged.any() and not tagged.all()
