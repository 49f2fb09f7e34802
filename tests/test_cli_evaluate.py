"""``layoutopt evaluate`` and ``layoutopt baseline laplacian``: outputs on good input, one-line
errors and exit 2 on bad."""

import json

import numpy as np
import pytest
from quad_cases import cube_quads

from layoutopt.cli import main
from layoutopt.embedding.embedding import Embedding
from layoutopt.io import read_obj_polygons, write_mesh, write_obj
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage, perturb_cage
from layoutopt.quads.quality import quad_triangles, quality_summary
from layoutopt.surface import shapes
from layoutopt.surface.mesh import load_mesh


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("evaluate")
    V, Q = cube_quads(3)
    write_obj(d / "cube_quads.obj", V, Q)
    write_mesh(d / "cube_surface.obj", *quad_triangles(V, Q))
    write_obj(d / "mixed.obj", V, [*Q[:-1].tolist(), Q[-1, :3].tolist()])
    Vs, Fs = shapes.icosphere(3, radius=2.0)
    write_mesh(d / "sphere.obj", Vs, Fs)
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=Vs)
    save_cage(d / "cube.obj", perturb_cage(Vc, polys, 0.3, seed=1), polys)
    return d


def test_evaluate_json_equals_the_library_summary(files, capsys):
    args = ["--mesh", str(files / "cube_surface.obj"), "--quads", str(files / "cube_quads.obj")]
    assert main(["evaluate", *args, "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    V, Q = cube_quads(3)
    ref = quality_summary(V, Q, surface=quad_triangles(V, Q))
    assert rep["quads"] == 54 and rep["sj_min"] == pytest.approx(1.0) and rep["inverted"] == 0
    assert rep["irregular_valence"] == {"3": 8}
    for k in ("sj_mean", "max_angle_max", "hausdorff", "rms", "aspect_mean"):
        assert rep[k] == pytest.approx(ref[k], abs=1e-12)


def test_evaluate_prints_a_summary(files, capsys):
    args = ["--mesh", str(files / "cube_surface.obj"), "--quads", str(files / "cube_quads.obj")]
    assert main(["evaluate", *args]) == 0
    out = capsys.readouterr().out
    assert "quads: 54" in out and "inverted (SJ <= 0): 0" in out and "Hausdorff" in out


@pytest.mark.parametrize(
    "quads, message",
    [("mixed.obj", "not a pure quad mesh"), ("missing.obj", "not found")],
)
def test_evaluate_bad_quads_is_one_line_and_exit_2(files, capsys, quads, message):
    args = ["--mesh", str(files / "cube_surface.obj"), "--quads", str(files / quads)]
    assert main(["evaluate", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_baseline_laplacian_writes_a_smoothed_embedding(files, tmp_path, capsys):
    out = tmp_path / "lap"
    args = ["--mesh", str(files / "sphere.obj"), "--layout", str(files / "cube.obj")]
    assert main(["baseline", "laplacian", *args, "--out", str(out), "--rounds", "2"]) == 0
    assert "2 smoothing rounds" in capsys.readouterr().out
    report = json.loads((out / "laplacian_report.json").read_text())
    assert report["rounds"] == 2 and len(report["step"]) == 2
    mesh = load_mesh(files / "sphere.obj")
    emb = Embedding.load(out / "laplacian.json", mesh)
    assert emb.layout.num_samples == 0 and emb.layout.num_patches == 6
    # The cage OBJ holds the corners in the file's coordinates (on the radius-2 sphere).
    Vc, polys = read_obj_polygons(out / "laplacian.obj")
    assert len(polys) == 6 and np.allclose(np.linalg.norm(Vc, axis=1), 2.0, atol=0.05)
    # The smoothed embedding is a valid input of the quad extraction.
    q = tmp_path / "q.obj"
    quads = ["quads", "--mesh", str(files / "sphere.obj"), "--embedding"]
    quads += [str(out / "laplacian.json"), "--out", str(q), "--quads", "96", "--quiet"]
    assert main(quads) == 0


@pytest.mark.parametrize("option", [["--rounds", "-1"], ["--step", "0"], ["--step", "1.5"]])
def test_baseline_laplacian_options_are_checked(files, tmp_path, capsys, option):
    args = ["--mesh", str(files / "sphere.obj"), "--layout", str(files / "cube.obj")]
    with pytest.raises(SystemExit) as exc:
        main(["baseline", "laplacian", *args, "--out", str(tmp_path / "x"), *option])
    assert exc.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_baseline_laplacian_smooths_a_repaired_start(tmp_path, capsys):
    # The pipeline's rule: optimize repairs an invalid projection (two cage corners swapped,
    # paper Appendix C) and baseline laplacian smooths the start it wrote. The repaired arcs go
    # around each other; as single geodesics they cross, so their samples are kept.
    from layoutopt import TriMesh
    from layoutopt.overlay.overlay import build_overlay

    V, F = shapes.icosphere(3)
    surface = TriMesh(V, F).normalized()  # as the pipeline's mesh rule writes it
    mesh_file = tmp_path / "mesh.obj"
    write_mesh(mesh_file, surface.V, surface.F)
    Vc, polys = cube_cage(k=1, fit_to=V)
    Vc[[0, 1]] = Vc[[1, 0]]
    save_cage(tmp_path / "swapped.obj", Vc, polys)
    mesh = ["--mesh", str(mesh_file)]
    run = [*mesh, "--layout", str(tmp_path / "swapped.obj"), "--out", str(tmp_path / "opt")]
    assert main(["optimize", *run, "--iterations", "1", "--quiet", "--no-pictures"]) == 0
    assert "repaired" in capsys.readouterr().err
    out = tmp_path / "lap"
    start = ["--layout", str(tmp_path / "opt" / "initial.json"), "--out", str(out)]
    assert main(["baseline", "laplacian", *mesh, *start]) == 0
    assert "arc samples kept" in capsys.readouterr().out
    report = json.loads((out / "laplacian_report.json").read_text())
    assert report["kept_samples"] and report["rounds"] >= 1
    emb = Embedding.load(out / "laplacian.json", load_mesh(mesh_file))
    assert emb.layout.num_samples > 0 and build_overlay(emb).is_valid
