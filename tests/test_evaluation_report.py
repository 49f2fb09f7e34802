"""Evaluation tables and figures: Table 1's row from a history, markdown, PNGs written."""

import numpy as np
import pytest
from PIL import Image
from quad_cases import cube_quads

from layoutopt.files import atomic_write_json
from layoutopt.io import read_json
from layoutopt.quads.features import feature_summary
from layoutopt.quads.quality import quad_quality, quad_triangles, quality_summary
from layoutopt.surface.features import detect_features
from layoutopt.surface.mesh import TriMesh
from pipeline.plots import FIGURE_WIDTH, quad_panels, quality_figure, view_camera
from pipeline.tables import (
    RUNTIME_COLUMNS,
    quality_markdown,
    runtime_markdown,
    runtime_row,
    write_runtime_table,
)


def record(i: int, embed: float, ev: float, bp: float, total: float) -> dict:
    return {
        "iteration": i,
        "energy": 10.0 / (i + 1),
        "accepted": True,
        "retries": 0,
        "rejections": [],
        "resampled": False,
        "seconds": {"embed": embed, "eval": ev, "backprop": bp, "total": total},
    }


def test_runtime_row_has_table_1_columns_and_shares(tmp_path):
    recs = [record(0, 1.0, 0.5, 2.0, 4.0), record(1, 2.0, 0.5, 4.0, 8.0)]
    path = tmp_path / "history.json"
    atomic_write_json(path, {"header": {"threads": 1}, "records": recs})
    row = runtime_row("bunny", path, 6000, 148)
    assert [k for k, _ in RUNTIME_COLUMNS] == [k for k in row if k != "threads"]
    assert row["iterations"] == 2 and row["total_min"] == pytest.approx(12.0 / 60)
    assert row["s_per_iter"] == pytest.approx(6.0)
    assert row["embed_pct"] == pytest.approx(25.0) and row["backprop_pct"] == pytest.approx(50.0)
    assert row["eval_pct"] == pytest.approx(100 / 12)
    md = runtime_markdown([row, {**row, "model": "spot", "embed_pct": 35.0}])
    lines = md.splitlines()
    assert lines[0].startswith("| Model | #Faces | #Patches")
    assert "| bunny | 6,000 | 148 | 2 | 0.20 | 6.000 | 25.0 | 8.3 | 50.0 |" in lines
    assert lines[-1].endswith("| 30.0 | 8.3 | 50.0 |")
    md_path, js_path = write_runtime_table([row], tmp_path / "runtime")
    assert read_json(js_path, "table")["rows"][0]["model"] == "bunny"
    assert md_path.read_text().startswith("| Model")


def test_quality_markdown_one_row_per_method():
    V, Q = cube_quads(2)
    s = quality_summary(V, Q)
    md = quality_markdown({"ours": s, "laplacian": s}).splitlines()
    assert len(md) == 4 and md[2].startswith("| ours | 24 | 1.000 |")
    assert "3:8" in md[3]
    assert md[2].count("|") == md[0].count("|")  # distances absent: empty cells


def test_quality_markdown_adds_the_crease_columns_for_a_surface_with_creases():
    """The box's quads on the box itself: its 12 edges are creases, every quad edge along
    them, nothing folded; a smooth surface's table keeps the plain columns."""
    V, Q = cube_quads(3)
    tri = TriMesh(*quad_triangles(V, Q))
    creased = quality_summary(V, Q) | feature_summary(V, Q, tri.V, detect_features(tri))
    smooth = quality_summary(V, Q) | feature_summary(V, Q, tri.V, None)
    md = quality_markdown({"ours": creased}).splitlines()
    assert md[0].endswith(
        "| crease coverage | crease dist max | straddling | folded > 30 deg | folded > 60 deg |"
    )
    assert md[2].endswith("| 100.0% | 0.00 | 0 | 0 | 0 |")
    assert "crease" not in quality_markdown({"ours": smooth})


def test_figures_are_written(tmp_path):
    V, Q = cube_quads(3)
    W = V + np.random.default_rng(0).normal(scale=0.2, size=V.shape)
    q = {"ours": quad_quality(V, Q), "laplacian": quad_quality(W, Q)}
    angles = {"ours": np.full((6, 4), 90.0), "laplacian": np.full((6, 4), 120.0)}
    out = quality_figure(q, tmp_path / "q.png", angles, energy=[3.0, 2.0, 1.5], title="cube")
    assert Image.open(out).size[0] == FIGURE_WIDTH  # drawn at the width a report shows it
    meshes = {k: (X, Q, qq) for (k, qq), X in zip(q.items(), (V, W))}
    for view, cam in (("front", None), ("worst", None), ("front", view_camera(V, (1, 1, 1)))):
        sheet = quad_panels(meshes, tmp_path / f"r_{view}.png", view=view, camera=cam)
        w, h = Image.open(sheet).size
        assert w == FIGURE_WIDTH and 400 < h < 700  # one row of two panels and the colour bar
