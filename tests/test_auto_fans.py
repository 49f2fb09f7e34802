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
from layoutopt.surface.mesh import TriMesh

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


def test_a_saddle_corner_narrow_in_3d_is_wide_on_the_surface():
    # a three-fold saddle (z = cos 3 theta on the unit ring, as at fandisk's feature corners
    # between three creases): angle sum above 360 degrees, in three equal parts between crests
    k = 48
    t = 2 * np.pi * np.arange(k) / k
    ring = np.stack([np.cos(t), np.sin(t), np.cos(3 * t)], axis=1)
    V = np.vstack([[0.0, 0.0, 0.0], ring])
    F = np.array([[0, 1 + i, 1 + (i + 1) % k] for i in range(k)])
    mesh = TriMesh(V, F)
    fan = vertex_fan(mesh, 0, np.arange(k))
    assert fan.total == pytest.approx(mesh.angle_sums[0]) and fan.total > 2.2 * np.pi
    crest0, crest1, crest2 = ring[0], ring[k // 3], ring[2 * k // 3]
    in_3d = np.degrees(np.arccos(crest0 @ crest2 / np.linalg.norm(crest0) / np.linalg.norm(crest2)))
    assert in_3d < 90
    # from the crest at 0 round past the one at 120 to the one at 240 degrees: two thirds
    assert fan.corner_angle(crest2, crest0) == pytest.approx(2 * fan.total / 3)
    assert fan.corner_angle(crest1, crest0) == pytest.approx(fan.total / 3)
