"""Offscreen renders: files exist, have the requested size, are not blank, show the arcs."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from layoutopt import render
from layoutopt.layout.init import cube_cage, quadriflow_cage
from layoutopt.surface import shapes


def load(path):
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def reddish(img):
    """Pixels where red clearly dominates (the default arc colour, under any shading)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 100) & (r > 2 * g) & (r > 2 * b)


def great_circle(a, b, k=40):
    a, b = np.asarray(a, float), np.asarray(b, float)
    t = np.linspace(0.0, 1.0, k)[:, None]
    P = (1 - t) * a + t * b
    return P / np.linalg.norm(P, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def sphere():
    return shapes.icosphere(3)


def test_render_layout_png(sphere, tmp_path):
    V, F = sphere
    corners = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    arcs = [great_circle(corners[i], corners[(i + 1) % 3]) for i in range(3)]
    samples = np.concatenate([a[[10, 20, 30]] for a in arcs])
    out = tmp_path / "sub" / "layout.png"
    got = render.render_layout(
        V,
        F,
        arcs,
        corners=corners,
        samples=samples,
        out=out,
        window_size=(320, 240),
        camera=[(3.0, 3.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)],
    )
    assert got == out and out.is_file()
    img = load(out)
    assert img.shape == (240, 320, 3)
    assert img.std() > 10
    assert reddish(img).sum() > 200
    # Temporary files of the atomic write are gone.
    assert [p.name for p in out.parent.iterdir()] == ["layout.png"]


def test_render_layout_without_arcs_has_no_red(sphere, tmp_path):
    V, F = sphere
    img = load(render.render_layout(V, F, out=tmp_path / "plain.png", window_size=(200, 150)))
    assert img.std() > 10
    assert reddish(img).sum() == 0


def test_render_layout_face_labels(sphere, tmp_path):
    V, F = sphere
    # Label faces by octant of their centroid: eight patches.
    C = V[F].mean(axis=1)
    labels = (C > 0) @ np.array([1, 2, 4])
    img = load(
        render.render_layout(
            V, F, face_labels=labels, out=tmp_path / "p.png", window_size=(300, 200)
        )
    )
    colours = np.unique(img.reshape(-1, 3) // 16, axis=0)
    assert len(colours) > 8


def test_patch_colors_distinguish_labels():
    rgb = render.patch_colors(np.array([5, 7, 5, 9]))
    assert rgb.shape == (4, 3)
    np.testing.assert_array_equal(rgb[0], rgb[2])
    assert not np.allclose(rgb[0], rgb[1]) and not np.allclose(rgb[1], rgb[3])
    assert (rgb >= 0).all() and (rgb <= 1).all()


def test_render_cage(tmp_path):
    V, F = shapes.rounded_cube(10)
    Vc, polys = cube_cage(k=2, samples_per_arc=2, fit_to=V)
    size = (300, 300)
    img = load(render.render_cage(V, F, Vc, polys, out=tmp_path / "cage.png", window_size=size))
    plain = load(render.render_layout(V, F, out=tmp_path / "plain.png", window_size=size))
    assert img.shape == (300, 300, 3)
    assert reddish(img).sum() > 200
    # Corners are drawn as dark spheres.
    dark = (img.max(axis=2) < 60).sum()
    assert dark > (plain.max(axis=2) < 60).sum() + 50


def test_render_mesh_quads_and_values(tmp_path):
    V, F = shapes.builtin("torus")
    Vq, quads = quadriflow_cage(V, F, 80)
    out = render.render_mesh(V, F, tmp_path / "q.png", quads=(Vq, quads), window_size=(400, 300))
    img = load(out)
    assert img.shape == (300, 400, 3)
    assert img.std() > 10
    # The polygon mesh itself with per-face values and its edges.
    values = np.arange(len(quads), dtype=float)
    img2 = load(
        render.render_mesh(
            Vq,
            quads,
            tmp_path / "v.png",
            face_values=values,
            show_edges=True,
            window_size=(400, 300),
        )
    )
    assert img2.std() > 10
    assert len(np.unique(img2.reshape(-1, 3) // 16, axis=0)) > 10


def test_render_embedding_uses_embedding_interface(sphere, tmp_path):
    from types import SimpleNamespace

    from layoutopt.surface.mesh import TriMesh

    V, F = sphere
    nodes = np.array(
        [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], *great_circle([1, 0, 0], [0, 1, 0], 5)[1:-1]]
    )
    arcs = [great_circle(nodes[i], nodes[(i + 1) % 3]) for i in range(3)]
    emb = SimpleNamespace(
        mesh=TriMesh(V, F),
        node_positions=lambda: nodes,
        layout=SimpleNamespace(is_corner=np.arange(len(nodes)) < 3),
        arc_polylines=lambda: arcs,
    )
    # the arcs lie in the first octant, which the isometric camera faces
    iso = {"window_size": (240, 180), "camera": "iso"}
    img = load(render.render_embedding(emb, tmp_path / "e.png", **iso))
    assert img.shape == (180, 240, 3)
    assert reddish(img).sum() > 100
    overlay = SimpleNamespace(V=V, F=F, patch_of_face=(V[F].mean(axis=1)[:, 2] > 0).astype(int))
    img2 = load(render.render_embedding(emb, tmp_path / "o.png", overlay=overlay, **iso))
    assert not np.array_equal(img, img2)


def orange(img):
    """Pixels of the crease colour (strong red, middling green, little blue)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 150) & (g > 0.4 * r) & (g < 0.8 * r) & (b < 0.3 * r)


def test_render_embedding_draws_the_crease_constraints_curves(tmp_path):
    """A box's edges are drawn like a boundary once its creases are attached (``optimize`` with
    features on), and not before."""
    from types import SimpleNamespace

    from quad_cases import cube_quads

    from layoutopt.quads.quality import quad_triangles
    from layoutopt.surface.creases import attach_creases
    from layoutopt.surface.features import detect_features
    from layoutopt.surface.mesh import TriMesh

    mesh = TriMesh(*quad_triangles(*cube_quads(3)))
    emb = SimpleNamespace(
        mesh=mesh,
        node_positions=lambda: np.zeros((0, 3)),
        layout=SimpleNamespace(is_corner=np.zeros(0, bool)),
        arc_polylines=lambda: [],
    )
    iso = {"window_size": (240, 180), "camera": "iso"}
    plain = load(render.render_embedding(emb, tmp_path / "plain.png", **iso))
    attach_creases(mesh, detect_features(mesh))
    creased = load(render.render_embedding(emb, tmp_path / "creased.png", **iso))
    assert orange(plain).sum() == 0 and orange(creased).sum() > 200
