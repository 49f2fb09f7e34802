"""``layoutopt evaluate``'s feature measures: detected creases, ``--feature-angle``,
``--no-features``, ``--features`` (a user's edge list), and the one-line refusal of a bad list."""

import json

import numpy as np
import pytest
from quad_cases import cube_quads

from layoutopt.cli import main
from layoutopt.io import write_mesh, write_obj
from layoutopt.quads.quality import quad_triangles
from layoutopt.surface.features import detect_features
from layoutopt.surface.mesh import TriMesh


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("features")
    V, Q = cube_quads(3)
    write_obj(d / "quads.obj", V, Q)
    write_mesh(d / "surface.obj", *quad_triangles(V, Q))
    return d


def evaluate(files, capsys, *extra) -> dict:
    args = ["--mesh", str(files / "surface.obj"), "--quads", str(files / "quads.obj")]
    assert main(["evaluate", *args, "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_creases_detected_by_default_and_covered(files, capsys):
    rep = evaluate(files, capsys)
    assert rep["feature_edges"] == 36 and rep["feature_chains"] == 12
    assert rep["feature_corners"] == 8 and rep["feature_length"] == pytest.approx(36, abs=1e-12)
    assert rep["feature_coverage"] == 1.0 and rep["feature_distance_max"] == 0.0
    assert rep["folded_30"] == 0 and rep["folded_60"] == 0


def test_no_features_and_an_angle_above_the_creases(files, capsys):
    for extra in (["--no-features"], ["--feature-angle", "95"]):
        rep = evaluate(files, capsys, *extra)
        assert rep["feature_coverage"] is None and rep["feature_edges"] == 0
        assert rep["folded_30"] == 0


def test_user_edge_list(files, capsys, tmp_path):
    V, Q = cube_quads(3)
    curves = detect_features(TriMesh(*quad_triangles(V, Q)))
    bottom = curves.edges[(V[curves.edges][:, :, 2] == 0).all(axis=1)]
    np.savetxt(tmp_path / "bottom.txt", bottom, fmt="%d")
    rep = evaluate(files, capsys, "--features", str(tmp_path / "bottom.txt"))
    assert rep["feature_edges"] == 12 and rep["feature_corners"] == 4
    assert rep["feature_length"] == pytest.approx(12, abs=1e-12) and rep["feature_coverage"] == 1.0


@pytest.mark.parametrize(
    "content, message",
    [("0 1\n3 70000\n", "line 2: vertex 70000 out of range"), ("0 x\n", "line 1: expected two")],
)
def test_bad_edge_list_one_line_exit_2(files, capsys, tmp_path, content, message):
    p = tmp_path / "bad.txt"
    p.write_text(content)
    args = ["--mesh", str(files / "surface.obj"), "--quads", str(files / "quads.obj")]
    assert main(["evaluate", *args, "--features", str(p)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and message in err and err.count("\n") == 1


def test_not_an_edge_exit_2(files, capsys, tmp_path):
    p = tmp_path / "bad.txt"
    p.write_text("0 55\n")  # vertices more than 1.5 apart, on a grid of unit edges
    V, _ = cube_quads(3)
    assert np.linalg.norm(V[0] - V[55]) > 1.5
    args = ["--mesh", str(files / "surface.obj"), "--quads", str(files / "quads.obj")]
    assert main(["evaluate", *args, "--features", str(p)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "line 1: 0 55 is not an edge of the mesh" in err
