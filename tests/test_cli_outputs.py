"""Results of several files are all or nothing, and inputs are checked against each other
(issue 24, classes 4, 5, 7 and 10): exact exit statuses and one-line messages."""

from __future__ import annotations

import json
import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import cli, write_sphere_pair

import layoutopt.cli.evaluate as evaluate_cli
import layoutopt.files as files_module
from layoutopt.errors import LayoutoptError
from layoutopt.files import MANIFEST_FILES, file_sha256
from layoutopt.io import read_obj_polygons, write_mesh, write_obj
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.surface import shapes

ERROR = "layoutopt: error: "


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("outputs")
    V, _ = write_sphere_pair(d)
    write_mesh(d / "fine.obj", *shapes.icosphere(3))
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=V)
    # the same cube with its patches numbered otherwise: as many patches, another layout
    save_cage(d / "renumbered.obj", Vc, polys[1:] + polys[:1])
    return d


def quads(files, out, *extra, mesh="sphere.obj", cage="cube.obj"):
    return ("quads", "--mesh", files / mesh, "--embedding", files / cage, "--out", out,
            "--quiet", *extra)  # fmt: skip


@pytest.fixture(scope="module")
def pair(files, tmp_path_factory):
    """A 294-quad mesh and its sidecar (k = 7 per chord), and a 600-quad one (k = 10)."""
    d = tmp_path_factory.mktemp("pair")
    for name, n in (("q", 294), ("big", 600)):
        code = cli_plain(*quads(files, d / f"{name}.obj", "--quads", n))
        assert code == 0
    return d


def cli_plain(*args) -> int:
    from layoutopt.cli import main

    return main([str(a) for a in args])


def snapshot(folder: Path) -> dict:
    """Every entry of a folder (hidden ones too) with its bytes."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


# ------------------------------------------------------------------ quads: OBJ and sidecar
@pytest.mark.slow
def test_the_sidecar_is_the_manifest_of_its_obj(pair):
    side = json.loads((pair / "q.quads.json").read_text())
    assert side[MANIFEST_FILES] == {"q.obj": file_sha256(pair / "q.obj")}
    assert sorted(p.name for p in pair.iterdir()) == [
        "big.obj",
        "big.quads.json",
        "q.obj",
        "q.quads.json",
    ]


@pytest.mark.parametrize("at", ["writing the OBJ", "between the two renames"])
def test_an_interrupted_quads_leaves_the_previous_pair_or_the_new_one(
    files, pair, tmp_path, capsys, monkeypatch, at
):
    folder = Path(shutil.copytree(pair, tmp_path / "f"))
    before = snapshot(folder)
    if at == "writing the OBJ":
        import layoutopt.quads.extract as extract

        def interrupted(*a, **k):
            raise KeyboardInterrupt

        monkeypatch.setattr(extract, "write_polygon_mesh", interrupted)
    else:
        real, calls = os.replace, []

        def replace(src, dst):
            if Path(dst).parent == folder:  # the commit's renames, not the staged writes
                calls.append(dst)
            if Path(dst) == folder / "q.obj" and len(calls) == 1:
                real(src, dst)
                raise KeyboardInterrupt  # the signal lands right after the OBJ's rename
            real(src, dst)

        monkeypatch.setattr(files_module.os, "replace", replace)
    code, err = cli(capsys, *quads(files, folder / "q.obj", "--quads", 600))
    assert (code, err) == (130, "layoutopt: interrupted\n")
    after = snapshot(folder)
    if at == "writing the OBJ":
        assert after == before  # the previous pair, nothing hidden left
    else:
        # the commit finished its renames: the new pair, complete and consistent
        assert sorted(after) == sorted(before)
        assert after["q.obj"] == before["big.obj"]
        side = json.loads(after["q.quads.json"])
        assert side[MANIFEST_FILES] == {"q.obj": file_sha256(folder / "q.obj")}


def test_a_sidecar_that_does_not_describe_its_obj_is_refused(files, pair, tmp_path, capsys):
    folder = Path(shutil.copytree(pair, tmp_path / "f"))
    shutil.copy(folder / "big.obj", folder / "q.obj")  # a kill -9 between the two renames
    code, err = cli(capsys, *quads(files, tmp_path / "o.obj", "--same-grids-as", folder / "q.obj"))
    assert (code, err) == (
        2,
        f"{ERROR}{folder / 'q.obj'}: is not the file q.quads.json describes (an interrupted or "
        "another run's write); rerun the command that made it\n",
    )


def test_same_grids_of_another_mesh_are_refused(files, pair, tmp_path, capsys):
    code, err = cli(capsys, *quads(files, tmp_path / "o.obj", "--same-grids-as", pair / "q.obj",
                                   mesh="fine.obj"))  # fmt: skip
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"{ERROR}{pair / 'q.quads.json'}: written for another mesh (mesh ")


def test_same_grids_of_another_layout_with_as_many_patches_are_refused(
    files, pair, tmp_path, capsys
):
    code, err = cli(capsys, *quads(files, tmp_path / "o.obj", "--same-grids-as", pair / "q.obj",
                                   cage="renumbered.obj"))  # fmt: skip
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(
        f"{ERROR}{pair / 'q.quads.json'}: its chord integers belong to another layout (layout "
        "signature "
    )
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_sidecar_is_refused_before_any_work(files, tmp_path, capsys):
    (tmp_path / "q.quads.json").mkdir()
    code, err = cli(capsys, *quads(files, tmp_path / "q.obj", "--quads", 100))
    assert (code, err) == (
        2,
        f"{ERROR}{tmp_path / 'q.quads.json'}: is a folder; give an output file name\n",
    )
    assert [p.name for p in tmp_path.iterdir()] == ["q.quads.json"]


@pytest.mark.parametrize("kind", ["file", "folder"])
def test_an_output_under_a_file_is_refused_before_any_work(files, tmp_path, capsys, kind):
    (tmp_path / "plain").write_text("x")
    out = tmp_path / "plain" / "sub" / "q.obj"
    if kind == "file":
        code, err = cli(capsys, *quads(files, out, "--quads", 100))
    else:
        code, err = cli(capsys, "baseline", "laplacian", "--mesh", files / "sphere.obj",
                        "--layout", files / "cube.obj", "--out", out.parent)  # fmt: skip
    target = out if kind == "file" else out.parent
    assert (code, err) == (2, f"{ERROR}{target}: cannot write: {tmp_path / 'plain'} is not a "
                              "folder\n")  # fmt: skip


# ------------------------------------------------------------------ correspond folder
def correspond(files, out, *extra):
    return ("correspond", "--mesh-a", files / "sphere.obj", "--mesh-b", files / "ellipsoid.obj",
            "--layout", files / "cube.obj", "--out", out, "--iterations", 0, "--no-picture",
            *extra)  # fmt: skip


@pytest.mark.slow
def test_a_correspond_rerun_replaces_the_whole_folder(files, tmp_path, capsys):
    out = tmp_path / "run"
    assert cli(capsys, *correspond(files, out))[0] == 0
    (out / "segmentation.png").write_bytes(b"an earlier run's picture")
    assert cli(capsys, *correspond(files, out, "--segments", 4))[0] == 0
    summary = json.loads((out / "summary.json").read_text())
    names = sorted(p.name for p in out.iterdir())
    # the stale picture is gone, nothing hidden is left, the summary lists every other file
    assert names == sorted([*summary[MANIFEST_FILES], "summary.json"])
    assert "segmentation.png" not in names and summary["segments"] == 4
    assert all(file_sha256(out / n) == h for n, h in summary[MANIFEST_FILES].items())


@pytest.mark.slow
def test_an_interrupted_correspond_leaves_the_previous_folder(files, tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    assert cli(capsys, *correspond(files, out))[0] == 0
    before = snapshot(out)
    import layoutopt.correspond.transfer as transfer

    real = transfer.write_labeled_ply

    def interrupted(path, *a, **k):
        if Path(path).name == "segmentation_b.ply":  # half the files are staged by then
            raise KeyboardInterrupt
        real(path, *a, **k)

    monkeypatch.setattr(transfer, "write_labeled_ply", interrupted)
    code, err = cli(capsys, *correspond(files, out, "--segments", 3))
    assert (code, err) == (130, "layoutopt: interrupted\n")
    assert snapshot(out) == before


def test_a_second_correspond_into_a_busy_folder_refuses(files, tmp_path, capsys):
    import socket

    from layoutopt.lock import LOCK, FolderLock

    out = tmp_path / "run"
    out.mkdir()
    with FolderLock(out, "correspond"):  # a live run (this process) writes the folder
        code, err = cli(capsys, *correspond(files, out))
    owner = f"layoutopt correspond (pid {os.getpid()} on {socket.gethostname()})"
    lock = f"(lock {out / LOCK}; remove it if that run is gone)"
    assert (code, err) == (2, f"{ERROR}{out}: in use by {owner} {lock}\n")
    assert sorted(out.iterdir()) == []  # nothing written, the owner's lock released
    assert cli(capsys, *correspond(files, out))[0] == 0
    assert not (out / LOCK).exists()  # the run released its own lock


# ------------------------------------------------------------------ evaluate
def test_evaluate_refuses_quads_of_another_mesh(files, pair, capsys):
    code, err = cli(capsys, "evaluate", "--mesh", files / "fine.obj", "--quads", pair / "q.obj")
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"{ERROR}{pair / 'q.quads.json'}: written for another mesh (mesh ")


def test_evaluate_warns_when_the_quads_are_far_from_the_surface(files, pair, capsys):
    # the ellipsoid has the sphere's faces (the same fingerprint) but another shape
    code, err = cli(
        capsys, "evaluate", "--mesh", files / "ellipsoid.obj", "--quads", pair / "q.obj"
    )
    assert code == 0 and err.count("\n") == 1
    assert err.startswith(f"layoutopt: warning: {pair / 'q.obj'} is up to 0.")
    assert err.endswith("a quad mesh of another surface or in other coordinates?\n")
    code, err = cli(capsys, "evaluate", "--mesh", files / "sphere.obj", "--quads", pair / "q.obj")
    assert (code, err) == (0, "")


def test_evaluate_counts_degenerate_quads_and_leaves_them_out(files, pair, tmp_path, capsys):
    V, polys = read_obj_polygons(pair / "q.obj")
    Q = np.array(polys)
    V[Q[0]] = V[Q[0]].mean(axis=0)  # quad 0 collapses to a point: zero area
    write_obj(tmp_path / "d.obj", V, Q)
    args = ("evaluate", "--mesh", files / "sphere.obj", "--quads", tmp_path / "d.obj")
    from layoutopt.cli import main

    assert main([str(a) for a in [*args, "--json"]]) == 0
    s = json.loads(capsys.readouterr().out)
    # one degenerate quad, out of the means: the rest is a fine sphere mesh (without the fix
    # Verdict's aspect ratio of the collapsed quad made the mean -1.8e27)
    assert s["degenerate"] == 1 and s["quads"] == 294
    assert 1 <= s["aspect_mean"] <= s["aspect_max"] < 10
    # its neighbours keep their area (a side of length 0 each: scaled Jacobian 0, counted)
    assert 0 <= s["sj_min"] <= s["sj_mean"] <= 1
    assert main([str(a) for a in args]) == 0
    assert "degenerate (zero-area) quads: 1, left out of the measures below\n" in (
        capsys.readouterr().out
    )


def test_evaluate_refuses_absurd_coordinates(files, pair, tmp_path, capsys):
    V, polys = read_obj_polygons(pair / "q.obj")
    V[0, 0] = 1e160
    write_obj(tmp_path / "far.obj", V, polys)
    code, err = cli(capsys, "evaluate", "--mesh", files / "sphere.obj", "--quads",
                    tmp_path / "far.obj")  # fmt: skip
    assert (code, err) == (
        2,
        f"{ERROR}{tmp_path / 'far.obj'}:1: a vertex coordinate of 1e+160 (at most 1e+100: larger "
        "ones overflow when squared)\n",
    )


# ------------------------------------------------------------------ messages
@pytest.mark.parametrize("path, kind", [("folder", "a folder"), ("/dev/null", "a device")])
def test_a_mesh_that_is_not_a_file_says_what_it_is(files, tmp_path, capsys, path, kind):
    path = tmp_path if path == "folder" else Path(path)
    code, err = cli(capsys, "evaluate", "--mesh", path, "--quads", files / "cube.obj")
    assert (code, err) == (2, f"{ERROR}{path}: is {kind}, not a mesh file\n")


def test_library_warnings_are_dropped_before_an_error_and_one_line_after_a_success(
    files, capsys, monkeypatch
):
    def warn_then(fail):
        def run(args):
            warnings.warn("overflow encountered\nin multiply", RuntimeWarning, stacklevel=1)
            warnings.warn("overflow encountered\nin multiply", RuntimeWarning, stacklevel=1)
            if fail:
                raise LayoutoptError("the real problem")
            return 0

        return run

    args = ("evaluate", "--mesh", files / "sphere.obj", "--quads", files / "cube.obj")
    monkeypatch.setattr(evaluate_cli, "run", warn_then(True))
    assert cli(capsys, *args) == (2, f"{ERROR}the real problem\n")
    monkeypatch.setattr(evaluate_cli, "run", warn_then(False))
    assert cli(capsys, *args) == (0, "layoutopt: warning: overflow encountered in multiply\n")


# ------------------------------------------------------------------ layout from a quad mesh
def test_layout_from_quads_refuses_a_quad_mesh_of_another_genus(files, tmp_path, capsys):
    from layoutopt.layout.init import torus_grid_cage

    write_obj(tmp_path / "torus.obj", *torus_grid_cage(4, 3, samples_per_arc=0))
    code, err = cli(capsys, "layout", "--mesh", files / "sphere.obj", "--out", tmp_path / "l.obj",
                    "--method", "from_quads", "--from-quads", tmp_path / "torus.obj")  # fmt: skip
    assert (code, err) == (
        2,
        f"{ERROR}{tmp_path / 'torus.obj'}: Euler characteristic 0 (genus 1), the surface's is 2 "
        "(genus 0): a quad mesh of another surface\n",
    )
    assert not (tmp_path / "l.obj").exists()


def test_layout_from_quads_refuses_a_quad_mesh_far_from_the_surface(files, pair, tmp_path, capsys):
    V, polys = read_obj_polygons(pair / "q.obj")
    write_obj(tmp_path / "big.obj", 3.0 * V, polys)
    code, err = cli(capsys, "layout", "--mesh", files / "sphere.obj", "--out", tmp_path / "l.obj",
                    "--method", "from_quads", "--from-quads", tmp_path / "big.obj")  # fmt: skip
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"{ERROR}{tmp_path / 'big.obj'}: up to 0.")
    assert err.endswith("of the bounding-box diagonal from the surface (at most 0.1): a quad "
                        "mesh of another shape or in other coordinates\n")  # fmt: skip
    # the quad mesh of the surface itself is taken
    code, err = cli(capsys, "layout", "--mesh", files / "sphere.obj", "--out", tmp_path / "l.obj",
                    "--method", "from_quads", "--from-quads", pair / "q.obj")  # fmt: skip
    assert (code, err) == (0, "")
