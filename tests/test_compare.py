"""The comparison driver: its optimization trace, the corner analysis, a whole (small) run."""

import json

import numpy as np
import pytest

from evaluation.compare import compare_model, corner_report, model_markdown, trajectory
from layoutopt.io import write_mesh
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.quads.baselines import unsampled
from layoutopt.quads.extract import extract_quads
from layoutopt.quads.quality import patch_corner_angles, quad_quality
from layoutopt.quads.sizes import embedded_arc_lengths, sizes_for_quad_count
from layoutopt.surface.shapes import builtin


def test_trajectory_retraces_the_optimization(sphere_cube):
    _, emb = sphere_cube
    emb = unsampled(emb)
    cfg = OptimizerConfig(iterations=6, resample_first=100)
    sizes = sizes_for_quad_count(emb.layout, embedded_arc_lengths(emb), 150)
    rows = trajectory(emb, cfg, sizes, at=(3,))
    assert [r["iteration"] for r in rows] == [0, 3, 6]
    ref = Optimizer(emb, cfg)
    ref.run()
    assert rows[-1]["energy"] == ref.last.evaluation.energy  # deterministic: the same run
    assert rows[-1]["energy"] < rows[0]["energy"]
    q = quad_quality(*(lambda e: (e.V, e.Q))(extract_quads(ref.last.embedding, sizes)))
    assert rows[-1]["sj_min"] == pytest.approx(q.scaled_jacobian.min())


def test_corner_report_locates_inverted_quads(sphere_cube):
    _, emb = sphere_cube
    emb = unsampled(emb)
    qe = extract_quads(emb, sizes_for_quad_count(emb.layout, embedded_arc_lengths(emb), 150))
    A = patch_corner_angles(emb)
    # Pretend the quads at layout corners of patch 0 are inverted.
    sj = np.ones(qe.num_quads)
    at_corner = (qe.Q < emb.layout.num_corners).any(axis=1)
    sj[at_corner & (qe.quad_patch == 0)] = -0.5
    rep = corner_report(emb, qe.Q, qe.quad_patch, sj)
    assert rep["inverted"] == 4 and rep["inverted_at_corners"] == 4
    assert rep["patches_with_inverted"] == 1
    assert rep["inverted_patch_corners"] == {0: np.round(A[0], 1).tolist()}
    assert rep["reflex"] == int((A > 180).sum()) and rep["angle_max"] == pytest.approx(A.max())


@pytest.mark.slow
def test_compare_model_end_to_end(tmp_path):
    src = tmp_path / "rounded_cube.obj"
    write_mesh(src, *builtin("rounded_cube"))
    out = tmp_path / "cmp"
    r = compare_model(
        "cube",
        src,
        out,
        faces=2000,
        patches=40,
        quads=600,
        config=OptimizerConfig(iterations=4),
        genus=0,
        view=(1, 1, 1),
    )
    assert set(r["summaries"]) == {"ours", "laplacian", "unoptimized", "quadriflow"}
    n = r["summaries"]["ours"]["quads"]
    assert r["summaries"]["laplacian"]["quads"] == r["summaries"]["unoptimized"]["quads"] == n
    assert abs(r["summaries"]["quadriflow"]["quads"] - n) <= 0.05 * n
    assert r["runtime"]["iterations"] == 4 and r["trajectory"][-1]["iteration"] == 4
    for name in ("comparison.json", "comparison.md", "quads_ours.obj", "quads_quadriflow.obj"):
        assert (out / name).is_file()
    assert json.loads((out / "comparison.json").read_text())["model"] == "cube"
    assert all((out / f"cube_{k}.png").is_file() for k in ("quality", "quads"))
    assert model_markdown(r).startswith("### cube")
