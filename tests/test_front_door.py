"""The library's front door: the README's script runs as written, and frames cannot be mixed up.

The README's "Library" section opens with a script that uses only top-level names; the test
takes that code block from the README itself (so the two cannot drift apart) and runs it in a
folder where it wrote ``mesh.obj``: a built-in sphere in a frame far from unit area and the
origin. The other tests close the kitten's trap: a cage made on the normalized mesh (the kitten's
automatic one) and embedded as if it were in the file's coordinates crossed its arcs.
"""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import cli

import layoutopt
from layoutopt.embedding.embedding import embed_cage
from layoutopt.io import write_obj
from layoutopt.overlay.overlay import build_overlay
from layoutopt.start.initial import projected_start
from layoutopt.surface import shapes

README = Path(__file__).resolve().parents[1] / "README.md"

#: The test surface's frame: scaled and moved far from the unit-area, centred one.
SCALE, OFFSET = 37.0, np.array([120.0, -45.0, 8.0])


def library_script() -> str:
    """The first Python block of the README's "Library" section."""
    text = README.read_text()
    section = text[text.index("## Library\n") :]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "README: no python block in the Library section"
    return match.group(1)


def write_surface(folder: Path) -> Path:
    V, F = shapes.icosphere(3)
    path = folder / "mesh.obj"
    write_obj(path, V * SCALE + OFFSET, F)
    return path


def test_the_script_uses_top_level_names_only():
    code = library_script()
    imports = re.findall(r"^\s*(?:from|import)\s+(\S+)", code, re.M)
    assert imports == ["layoutopt"]
    names = set(re.findall(r"layoutopt\.(\w+)", code))
    assert names <= set(layoutopt.__all__), sorted(names - set(layoutopt.__all__))
    statements = "\n".join(line.split("#")[0] for line in code.splitlines())
    assert "transform" not in statements  # no frame flag to get right


def test_every_export_resolves():
    for name in layoutopt.__all__:
        assert getattr(layoutopt, name) is not None, name
    # a verb named like a subpackage would shadow it once the subpackage is imported
    assert not {"optimize", "correspond", "quads", "start"} & set(layoutopt.__all__)


def test_readme_library_script_runs(tmp_path, monkeypatch, capsys):
    write_surface(tmp_path)
    monkeypatch.chdir(tmp_path)
    scope = runpy.run_path(str(_script_file(tmp_path)), run_name="__main__")
    out = capsys.readouterr().out
    assert "initial embedding is valid" in out
    report = scope["report"]
    assert report["quads"] > 0 and report["inverted"] == 0
    assert report["hausdorff"] < 0.05  # relative to the diagonal: the quads lie on the surface
    # the quads come back in the file's coordinates: on the sphere of radius SCALE at OFFSET
    V = np.array(
        [
            [float(x) for x in line.split()[1:4]]
            for line in (tmp_path / "quads.obj").open()
            if line.startswith("v ")
        ]  # fmt: skip
    )
    radius = np.linalg.norm(V - OFFSET, axis=1)
    assert abs(np.median(radius) - SCALE) < 0.05 * SCALE
    mesh = scope["mesh"]
    reloaded = layoutopt.Embedding.load(tmp_path / "state.json", mesh)
    np.testing.assert_array_equal(reloaded.node_positions(), scope["emb"].node_positions())


def _script_file(folder: Path) -> Path:
    path = folder / "script.py"
    path.write_text(library_script())
    return path


@pytest.fixture(scope="module")
def surfaces(tmp_path_factory):
    """The test surface in its file's frame and normalized (as ``load_mesh`` gives it)."""
    path = write_surface(tmp_path_factory.mktemp("frames"))
    return layoutopt.load_mesh(path, normalize=False), layoutopt.load_mesh(path)


def test_a_layout_of_the_normalized_mesh_embeds_validly(surfaces):
    raw, mesh = surfaces
    cage = layoutopt.make_layout(mesh, "cube", k=2)
    assert cage.frame is mesh.transform
    start = layoutopt.initial_embedding(mesh, cage)
    assert start.projected_valid and not start.repaired
    # the trap the Cage closes: these vertices taken for file coordinates are normalized twice
    # (37 times too small, about the origin), and their projection is no embedding of the cage
    try:
        _, trap = embed_cage(mesh, cage.vertices, cage.polygons, transform=True)
        valid = build_overlay(trap).is_valid
    except layoutopt.EmbeddingError:  # nodes on one point
        valid = False
    assert not valid


def test_a_layout_of_the_file_frame_mesh_embeds_on_the_normalized_one(surfaces):
    raw, mesh = surfaces
    cage = layoutopt.make_layout(raw, "cube", k=2)  # in the file's coordinates
    start = layoutopt.initial_embedding(mesh, cage)
    assert start.projected_valid
    same = layoutopt.initial_embedding(mesh, layoutopt.make_layout(mesh, "cube", k=2))
    # the same cube up to round-off; a node on a mesh edge may land in either face, pushed
    # inside by NODE_MARGIN (1e-4 on this unit-area sphere of radius 0.28)
    np.testing.assert_allclose(
        start.embedding.node_positions(), same.embedding.node_positions(), atol=1e-3
    )


def test_a_cage_file_is_read_in_the_files_coordinates(surfaces, tmp_path):
    raw, mesh = surfaces
    layoutopt.make_layout(raw, "cube", k=2).save(tmp_path / "cage.obj")
    cage = layoutopt.read_cage(tmp_path / "cage.obj")
    by_cage = layoutopt.initial_embedding(mesh, cage).embedding
    by_path = layoutopt.initial_embedding(mesh, tmp_path / "cage.obj").embedding
    _, by_loader = layoutopt.load_layout(tmp_path / "cage.obj", mesh)
    for emb in (by_path, by_loader):
        np.testing.assert_array_equal(emb.node_positions(), by_cage.node_positions())


def test_make_layout_refuses_unknown_and_missing_options(surfaces):
    _, mesh = surfaces
    with pytest.raises(layoutopt.LayoutError, match="takes no option 'patches'"):
        layoutopt.make_layout(mesh, "cube", patches=3)
    with pytest.raises(layoutopt.LayoutError, match="needs the option 'path'"):
        layoutopt.make_layout(mesh, "file")
    with pytest.raises(layoutopt.LayoutError, match="unknown layout method 'spiral'"):
        layoutopt.make_layout(mesh, "spiral")


def test_an_embedding_on_another_mesh_is_refused(surfaces):
    raw, mesh = surfaces
    start = layoutopt.initial_embedding(raw, layoutopt.make_layout(raw, "cube"))
    with pytest.raises(layoutopt.MeshError, match="transfer_valid"):
        layoutopt.initial_embedding(mesh, start.embedding)


def test_cli_layout_method_file_writes_the_users_cage(surfaces, tmp_path, capsys):
    raw, _ = surfaces
    mesh_path = write_surface(tmp_path)
    cage = layoutopt.make_layout(raw, "cube", k=2)
    cage.save(tmp_path / "mine.obj")
    out = tmp_path / "L.obj"
    code, err = cli(capsys, "layout", "--mesh", mesh_path, "--method", "file", "--cage",
                    tmp_path / "mine.obj", "--out", out)  # fmt: skip
    assert code == 0, err
    np.testing.assert_array_equal(layoutopt.read_cage(out).vertices, cage.vertices)
    code, err = cli(capsys, "layout", "--mesh", mesh_path, "--method", "file", "--out", out)
    assert code == 2 and "--method file needs --cage C.obj" in err


def test_projected_start_reports_without_repairing(tmp_path):
    V, F = shapes.noisy(*shapes.icosphere(3), 1.0, seed=0)
    mesh = layoutopt.TriMesh(V, F).normalized()
    start = projected_start(mesh, layoutopt.make_layout(mesh, "cube"))
    assert not start.projected_valid and not start.repaired
    assert start.note() == f"initial embedding is invalid: {start.projected_reason}"
    with pytest.raises(layoutopt.EmbeddingError, match="arcs cross"):
        start.valid_embedding()


@pytest.mark.slow
def test_an_automatic_layout_of_a_file_far_from_unit_frame_embeds_validly(surfaces):
    # the kitten's case: the automatic layout runs on the normalized copy of the mesh and its
    # cage comes back in the mesh's frame, which initial_embedding keeps (no second normalization)
    raw, mesh = surfaces
    for surface in (mesh, raw):
        cage = layoutopt.make_layout(surface, "auto", patches=30)
        assert cage.frame is surface.transform
        start = layoutopt.initial_embedding(mesh, cage)
        assert start.projected_valid, start.note()
