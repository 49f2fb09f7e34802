"""Command line and pipeline scripts: outputs on good input, one-line errors and exit 2 on bad."""

import json

import numpy as np
import pytest

from layoutopt.cli import main
from layoutopt.io import write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage, torus_grid_cage
from layoutopt.surface import shapes
from pipeline import prepare_mesh


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    V, F = shapes.icosphere(3, radius=2.0)
    write_mesh(d / "sphere.obj", V, F)
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=V)
    save_cage(d / "cube.obj", Vc, polys)
    Vt, Pt = torus_grid_cage(4, 3)
    save_cage(d / "torus_cage.obj", Vt, Pt)
    # non-manifold: an extra face on an existing edge
    Vn = np.vstack([V, [[5.0, 5.0, 5.0]]])
    Fn = np.vstack([F, [[F[0, 0], F[0, 1], len(V)]]])
    write_mesh(d / "nonmanifold.obj", Vn, Fn)
    (d / "open_cage.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n")
    return d


def test_check_prints_counts(files, capsys):
    assert (
        main(["check", "--mesh", str(files / "sphere.obj"), "--layout", str(files / "cube.obj")])
        == 0
    )
    out = capsys.readouterr().out
    assert "genus 0" in out and "8 corners" in out and "12 arcs" in out and "6 patches" in out
    assert "initial embedding: usable" in out


def test_check_json(files, capsys):
    main(
        [
            "check",
            "--mesh",
            str(files / "sphere.obj"),
            "--layout",
            str(files / "cube.obj"),
            "--json",
        ]
    )
    rep = json.loads(capsys.readouterr().out)
    assert rep["layout"]["patches"] == 6 and rep["surface"]["genus"] == 0
    assert rep["embedding"]["valid"] and rep["embedding"]["energy"] > 0


@pytest.mark.parametrize(
    "mesh, layout, message",
    [
        ("missing.obj", "cube.obj", "mesh file not found"),
        ("nonmanifold.obj", "cube.obj", "non-manifold"),
        ("sphere.obj", "missing_cage.obj", "layout file not found"),
        ("sphere.obj", "torus_cage.obj", "genus 1 differs"),
        ("sphere.obj", "open_cage.obj", "one side only"),
    ],
)
def test_bad_input_gives_one_line_and_exit_2(files, capsys, mesh, layout, message):
    code = main(["check", "--mesh", str(files / mesh), "--layout", str(files / layout)])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_render_writes_png(files, tmp_path):
    out = tmp_path / "p.png"
    assert (
        main(
            [
                "render",
                "--mesh",
                str(files / "sphere.obj"),
                "--layout",
                str(files / "cube.obj"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_optimize_writes_results_and_resumes(files, tmp_path):
    args = ["optimize", "--mesh", str(files / "sphere.obj"), "--layout", str(files / "cube.obj")]
    args += [
        "--out",
        str(tmp_path),
        "--iterations",
        "6",
        "--quiet",
        "--no-pictures",
        "--w-align",
        "0",
    ]
    assert main(args) == 0
    for name in ("initial.json", "optimized.json", "optimized.obj", "overlay.obj", "history.json"):
        assert (tmp_path / name).is_file(), name
    # the overlay is in the source's coordinates, like the other OBJs (a sphere of radius 2)
    from layoutopt.io import read_obj_polygons

    Vo, _ = read_obj_polygons(tmp_path / "overlay.obj")
    np.testing.assert_allclose(np.linalg.norm(Vo, axis=1), 2.0, atol=0.05)
    hist = json.loads((tmp_path / "history.json").read_text())
    assert len(hist["records"]) == 6
    assert hist["header"]["threads"] == 1 and hist["header"]["config"]["iterations"] == 6
    assert hist["header"]["config"]["weights"]["w_align"] == 0
    assert not (tmp_path / "direction_field.json").exists()  # alignment off
    assert (
        main(
            [
                *args[:7],
                "--iterations",
                "9",
                "--quiet",
                "--no-pictures",
                "--w-align",
                "0",
                "--resume",
            ]
        )
        == 0
    )
    assert len(json.loads((tmp_path / "history.json").read_text())["records"]) == 9
    # the optimized embedding reloads as a layout for a further run
    rerun = [
        "check",
        "--mesh",
        str(files / "sphere.obj"),
        "--layout",
        str(tmp_path / "optimized.json"),
    ]
    assert main(rerun) == 0


def test_optimize_with_alignment_reports_field_singularities(files, tmp_path):
    args = ["optimize", "--mesh", str(files / "sphere.obj"), "--layout", str(files / "cube.obj")]
    assert (
        main([*args, "--out", str(tmp_path), "--iterations", "2", "--quiet", "--no-pictures"]) == 0
    )
    field = json.loads((tmp_path / "direction_field.json").read_text())
    assert field["total_index"] == pytest.approx(2.0)  # Poincare-Hopf on a sphere
    hist = json.loads((tmp_path / "history.json").read_text())
    assert set(hist["records"][-1]["terms"]) == {"dist", "align", "corner"}


def test_invalid_initial_embedding_is_repaired_and_optimized(files, tmp_path, capsys):
    # a cage whose corners are scrambled crosses its own arcs on the surface
    from layoutopt.layout.cage import load_cage

    Vc, polys = load_cage(files / "cube.obj")
    Vc = Vc.copy()
    Vc[[0, 7]] = Vc[[7, 0]]
    save_cage(tmp_path / "bad.obj", Vc, polys)
    args = ["optimize", "--mesh", str(files / "sphere.obj"), "--layout", str(tmp_path / "bad.obj")]
    code = main(
        [*args, "--out", str(tmp_path / "run"), "--iterations", "2", "--quiet", "--no-pictures"]
    )
    err = capsys.readouterr().err
    assert code == 0 and err.count("\n") == 1
    assert "initial embedding is invalid (arcs cross" in err and "repaired" in err
    assert (tmp_path / "run" / "optimized.json").exists()


def test_pipeline_scripts(tmp_path):
    mesh = tmp_path / "m.obj"
    assert (
        prepare_mesh.main(["--source", "builtin:torus", "--faces", "1500", "--out", str(mesh)]) == 0
    )
    cage = tmp_path / "c.obj"
    assert (
        main(
            [
                "layout",
                "--mesh",
                str(mesh),
                "--method",
                "torus_grid",
                "--k",
                "6",
                "--out",
                str(cage),
            ]
        )
        == 0
    )
    assert main(["check", "--mesh", str(mesh), "--layout", str(cage)]) == 0
    assert prepare_mesh.main(["--source", "builtin:nope", "--out", str(tmp_path / "x.obj")]) == 2
    assert not (tmp_path / "x.obj").exists()
