"""Cameras chosen from the shape: the detected up axis of y-up and z-up meshes, upright views
that fill the picture, close-ups, and decimated drawing of large surfaces."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from layoutopt import camera, render
from layoutopt.surface.shapes import bundled_bunny_path

#: Rotations taking the +z axis to each candidate up direction.
TO_UP = {
    "+z": np.eye(3),
    "-z": np.diag([1.0, -1.0, -1.0]),
    "+y": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),  # z -> y
    "-y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),  # z -> -y
}


def cone_along(up: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A cone resting on its flat base, apex along ``up``, wider in x than in the other
    horizontal direction; returns V, F and the apex."""
    cone = trimesh.creation.cone(radius=1.0, height=2.5, sections=48)
    V = cone.vertices * [1.6, 1.0, 1.0]  # base z = 0, apex z = 2.5
    R = TO_UP[up]
    return V @ R.T, np.asarray(cone.faces), R @ [0, 0, 2.5]


@pytest.mark.parametrize("up", list(TO_UP))
def test_detected_up_is_the_cone_apex_side(up):
    V, F, _ = cone_along(up)
    np.testing.assert_array_equal(camera.detect_up(V, F), camera.up_vector(up))


@pytest.mark.parametrize("up", ["+y", "+z", "-z"])
def test_both_views_show_the_apex_above_the_base_and_fill_the_picture(up):
    V, F, apex = cone_along(up)
    base_centre = np.zeros(3)
    cams = camera.shape_cameras(V, F, aspect=1.5)
    assert set(cams) == {"front", "side"}
    for cam in cams.values():
        p = cam.project(np.stack([apex, base_centre]), aspect=1.5)
        assert p[0, 1] > p[1, 1] + 0.5  # apex well above the base in the picture
        q = cam.project(V, aspect=1.5)
        assert np.all(np.abs(q[:, 0]) <= 1.5 + 1e-9) and np.all(np.abs(q[:, 1]) <= 1 + 1e-9)
        # framed: the model reaches within 10% of the picture's border on one axis
        assert max(np.abs(q[:, 0]).max() / 1.5, np.abs(q[:, 1]).max()) > 0.9
    # the front view looks across the narrow horizontal axis (y of the cone's own frame)
    narrow = TO_UP[up] @ [0, 1.0, 0]
    right, _, back = cams["front"].frame()
    assert abs(back @ narrow) > 0.9 and abs(right @ (TO_UP[up] @ [1.0, 0, 0])) > 0.9


def test_a_declared_up_axis_overrides_the_detected_one():
    V, F, _ = cone_along("+z")
    cams = camera.shape_cameras(V, F, up=camera.up_vector("y"))
    for cam in cams.values():
        _, picture_up, _ = cam.frame()
        assert picture_up @ [0, 1, 0] > 0.9
    with pytest.raises(ValueError, match="up axis 'w'"):
        camera.up_vector("w")


def test_the_rendered_cone_stands_upright(tmp_path):
    """In the picture itself the cone is narrower near the top than near the bottom."""
    V, F, _ = cone_along("-y")
    out = render.render_mesh(V, F, tmp_path / "cone.png", window_size=(400, 300))
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    rows = np.flatnonzero((img.sum(axis=2) < 700).any(axis=1))  # rows the model covers
    width = (img.sum(axis=2) < 700).sum(axis=1)
    top, bottom = rows[0], rows[-1]
    third = (bottom - top) // 3
    assert width[top : top + third].mean() < 0.6 * width[bottom - third : bottom].mean()


def test_front_and_side_views_are_different_pictures(tmp_path):
    V, F, _ = cone_along("+z")
    out = render.render_layout(V, F, out=tmp_path / "two.png", window_size=(400, 200))
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    front, side = img[:, :200], img[:, 200:]
    # the cone is 1.6 times wider in x: the front view shows the wide silhouette
    covered = [(p.sum(axis=2) < 700).any(axis=0).sum() for p in (front, side)]
    assert covered[0] > 1.2 * covered[1]


def test_pymeshlabs_bunny_is_y_up_with_its_ears_at_the_top():
    m = trimesh.load(bundled_bunny_path(), process=False, force="mesh")
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    np.testing.assert_array_equal(camera.detect_up(V, F), [0, 1, 0])
    ears = V[V[:, 1] > np.quantile(V[:, 1], 0.99)]
    for cam in camera.shape_cameras(V, F).values():
        assert cam.project(ears)[:, 1].min() > cam.project(V)[:, 1].mean()


def test_closeup_frames_the_region_from_outside():
    V, F, _ = cone_along("+z")
    centre = V[np.argmax(V[:, 0])]  # a point on the rim of the base
    cam = camera.closeup_camera(V, F, centre, 0.3, camera.up_vector("z"))
    assert np.linalg.norm(cam.position - centre) < 0.5 * np.linalg.norm(np.ptp(V, axis=0)) * 3
    assert (cam.position - centre) @ [1, 0, 0] > 0  # looks from the outside (+x side)
    np.testing.assert_allclose(cam.project(centre[None])[0], 0, atol=1e-9)


def test_a_large_surface_is_drawn_decimated_with_its_labels_carried():
    sphere = trimesh.creation.icosphere(subdivisions=5)  # 20480 faces
    V, F = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    labels = (V[F].mean(axis=1)[:, 2] > 0).astype(int)
    shown = render.screen_surface(V, F, labels, 2000)
    assert len(shown.F) <= 2000 and len(shown.F) > 1500
    assert shown.deviation < 0.05
    side = (shown.V[shown.F].mean(axis=1)[:, 2] > 0).astype(int)
    far = np.abs(shown.V[shown.F].mean(axis=1)[:, 2]) > 0.1
    np.testing.assert_array_equal(shown.labels[far], side[far])
    same = render.screen_surface(V, F, labels, len(F))
    assert same.F is F and same.deviation == 0.0


def test_a_dense_polyline_is_thinned_to_the_picture_keeping_its_ends():
    t = np.linspace(0, np.pi, 20001)
    P = np.c_[np.cos(t), np.sin(t), np.zeros_like(t)]  # a half circle, length pi
    Q = render.screen_polyline(P, 0.01)
    assert 300 < len(Q) < 330  # about one point per step
    np.testing.assert_array_equal(Q[[0, -1]], P[[0, -1]])
    # every dropped point lies within one step of a kept one
    d = np.linalg.norm(P[:, None, :2] - Q[None, ::1, :2], axis=2).min(axis=1)
    assert d.max() <= 0.01
    np.testing.assert_array_equal(render.screen_polyline(P[:2], 0.01), P[:2])
