"""Coarse-to-fine optimization (paper Section 7.3): levels in the history, the result on the input
mesh, the command line's options."""

import json

import pytest

from layoutopt import TriMesh
from layoutopt.cli import main
from layoutopt.embedding.embedding import embed_cage
from layoutopt.errors import MeshError
from layoutopt.io import write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage, perturb_cage
from layoutopt.optimize.multires import coarse_to_fine, fine_config, remesh_level
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface import shapes


@pytest.fixture(scope="module")
def sphere_start():
    mesh = TriMesh(*shapes.icosphere(4), name="sphere").normalized()
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=mesh.V)
    _, emb = embed_cage(mesh, perturb_cage(Vc, polys, 0.3, seed=1), polys, transform=False)
    return emb


def test_remesh_level_keeps_the_frame(sphere_start):
    mesh = sphere_start.mesh
    coarse = remesh_level(mesh, 800)
    assert abs(coarse.num_faces - 800) <= 40 and coarse.transform == mesh.transform
    assert coarse.total_area == pytest.approx(mesh.total_area, rel=0.02)


def test_coarse_to_fine_records_levels_and_ends_on_the_input_mesh(sphere_start):
    emb = sphere_start
    cfg = OptimizerConfig(iterations=30, levels=(400, 1200), refine_iterations=10)
    seen = []
    opt = coarse_to_fine(emb, cfg, on_level=lambda k, mesh: seen.append((k, mesh.num_faces)))
    assert [k for k, _ in seen] == [0, 1]
    assert seen[0][1] < seen[1][1] < emb.mesh.num_faces
    assert opt.last.embedding.mesh is emb.mesh and opt.level == 2
    assert opt.config.iterations == 10 == fine_config(cfg).iterations
    opt.run()
    levels = [r["level"] for r in opt.history]
    assert levels == sorted(levels) and set(levels) == {0, 1, 2}
    assert levels.count(0) <= 30 and levels.count(1) <= 30 and levels.count(2) == 10
    # the refinement starts from the coarse result: what the coarse levels gained survives
    e0 = Optimizer(emb, cfg).last.evaluation.energy
    fine_records = [r for r in opt.history if r["level"] == 2]
    assert fine_records[0]["energy"] < e0
    assert opt.last.evaluation.energy < e0 and build_overlay(opt.last.embedding).is_valid


def test_single_resolution_records_level_zero(sphere_start):
    opt = Optimizer(sphere_start, OptimizerConfig(iterations=2))
    opt.run()
    assert [r["level"] for r in opt.history] == [0, 0]
    assert fine_config(opt.config) is opt.config


@pytest.mark.parametrize("levels", [(1200, 400), (4000, 6000), (800, 800)])
def test_levels_must_increase_below_the_input_mesh(sphere_start, levels):
    with pytest.raises(MeshError, match=r"^levels \[.*\] must increase and stay below the input"):
        coarse_to_fine(sphere_start, OptimizerConfig(levels=levels))


def optimize_cube_on_sphere(folder):
    """The start of an ``optimize`` command line: a perturbed cube cage on a sphere, written to
    ``folder``."""
    V, F = shapes.icosphere(4, radius=2.0)
    write_mesh(folder / "sphere.obj", V, F)
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=V)
    save_cage(folder / "cube.obj", perturb_cage(Vc, polys, 0.3, seed=1), polys)
    return ["optimize", "--mesh", str(folder / "sphere.obj"), "--layout", str(folder / "cube.obj")]


def test_cli_coarse_faces_and_levels(tmp_path, capsys):
    base = optimize_cube_on_sphere(tmp_path)
    base += ["--iterations", "8", "--refine-iterations", "3", "--no-pictures"]
    assert main([*base, "--out", str(tmp_path / "a"), "--coarse-faces", "600"]) == 0
    assert "level 0: " in capsys.readouterr().err
    hist = json.loads((tmp_path / "a" / "history.json").read_text())
    assert hist["header"]["config"]["levels"] == [600]
    assert [r["level"] for r in hist["records"]][-3:] == [1, 1, 1]
    assert {r["level"] for r in hist["records"]} == {0, 1}
    assert main([*base, "--out", str(tmp_path / "b"), "--levels", "300,900", "--quiet"]) == 0
    hist = json.loads((tmp_path / "b" / "history.json").read_text())
    assert {r["level"] for r in hist["records"]} == {0, 1, 2}
    for bad in (["--levels", "900,300"], ["--levels", "3,x"], ["--coarse-faces", "2"]):
        with pytest.raises(SystemExit) as exc:
            main([*base, "--out", str(tmp_path / "c"), *bad])
        assert exc.value.code == 2
    capsys.readouterr()
    # a level at or above the mesh's face count: one line, exit 2
    assert main([*base, "--out", str(tmp_path / "d"), "--coarse-faces", "50000", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "must increase and stay below the input mesh's 5120 faces" in err
    assert err.count("\n") == 1 and not (tmp_path / "d" / "initial.json").exists()


def test_cli_resumes_the_input_mesh_level(tmp_path, capsys):
    base = optimize_cube_on_sphere(tmp_path)
    base += ["--iterations", "6", "--coarse-faces", "600", "--quiet", "--no-pictures"]
    out = ["--out", str(tmp_path / "run")]
    assert main([*base, *out, "--refine-iterations", "5"]) == 0
    full = json.loads((tmp_path / "run" / "history.json").read_text())["records"]
    assert main([*base, "--out", str(tmp_path / "cut"), "--refine-iterations", "2"]) == 0
    # the checkpoint holds the coarse records and two of the input mesh's; three more follow
    assert (
        main([*base, "--out", str(tmp_path / "cut"), "--refine-iterations", "5", "--resume"]) == 0
    )
    resumed = json.loads((tmp_path / "cut" / "history.json").read_text())["records"]
    assert [r["level"] for r in resumed] == [r["level"] for r in full]
    assert [r["energy"] for r in resumed] == [r["energy"] for r in full]
