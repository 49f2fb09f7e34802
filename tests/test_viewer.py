"""The interactive viewer: one self-contained HTML page, the meshes' data inline and upright."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import trimesh

from pipeline.viewer import sj_colors, viewer_html


def cone_z_up():
    cone = trimesh.creation.cone(radius=1.0, height=2.5, sections=12)
    return np.asarray(cone.vertices), np.asarray(cone.faces)


def floats(b64: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(b64), dtype="<f4").reshape(-1, 3)


def test_the_page_is_self_contained_and_holds_every_method():
    V, F = cone_z_up()
    Q = np.c_[F, F[:, 2]]  # degenerate quads are quads to the viewer
    page = viewer_html(
        "cone", {"ours": (V, Q, np.linspace(0, 1, len(Q))), "b": (V, Q, np.ones(len(Q)))}
    )
    assert not re.search(r"https?://|<script[^>]+src=|<link", page)  # nothing fetched
    data = json.loads(re.search(r"const DATA = (\{.*?\});\n", page).group(1))
    assert list(data) == ["ours", "b"]
    P = floats(data["ours"]["position"])
    assert len(P) == 3 * 2 * len(Q)  # two triangles per quad, three corners each
    assert len(floats(data["ours"]["lines"])) == 2 * 4 * len(Q)  # four edges per quad
    # upright: the apex (z up in the file) is the highest point on screen (+y), unit radius
    apex = P[np.argmax(P[:, 1])]
    centre = 0.5 * (P.min(axis=0) + P.max(axis=0))
    assert np.linalg.norm(P - centre, axis=1).max() <= 1.0 + 1e-6
    assert apex[1] > 0.5 and abs(apex[0]) < 1e-3 and abs(apex[2]) < 1e-3


def test_colours_run_from_red_to_green():
    c = sj_colors(np.array([-0.5, 0.0, 0.5, 1.0, 2.0]))
    np.testing.assert_allclose(c[0], c[1])
    np.testing.assert_allclose(c[3], c[4])
    assert c[1, 0] > 0.6 and c[1, 1] < 0.1 and c[3, 1] > c[3, 0]
