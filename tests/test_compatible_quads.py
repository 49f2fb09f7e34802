"""Compatible quad meshes (issue 23): one layout on several surfaces, quads with one set of chord
integers, vertex ``i`` of one quad mesh the same point as vertex ``i`` of the others.

The surfaces are an icosphere and smooth deformations of it with the same face list, so the
true correspondence is known (vertex ``i`` is vertex ``i``; a point at face ``f``, barycentrics
``b`` is the point at ``f``, ``b``).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from cli_helpers import cli

from layoutopt import TriMesh
from layoutopt.correspond.align import align_surfaces
from layoutopt.correspond.common import common_collection, common_layout
from layoutopt.correspond.quads import (
    carry_sizes,
    compatible_quads,
    mean_arc_lengths,
    quad_checks,
    same_connectivity,
    truth_errors,
)
from layoutopt.embedding.embedding import embed_cage
from layoutopt.errors import LayoutError
from layoutopt.io import read_obj_polygons, write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage, split_into_triangles
from layoutopt.optimize.optimizer import OptimizerConfig
from layoutopt.quads.sidecar import read_sidecar
from layoutopt.quads.sizes import sizes_fitted_to_quad_count
from layoutopt.surface import shapes

ROOT = Path(__file__).resolve().parents[1]
QUADS = 216  # 6 x 6 on each of the cube layout's 6 patches: reachable exactly
#: Bound on the mean error of the quad vertices on a smooth deformation, unoptimized embeddings
#: (unit area; measured 0.048 and 0.055 for the two deformations below at 300 quads): the
#: harmonic maps of a patch do not reproduce the deformation exactly.
DEFORMED_MEAN, DEFORMED_MAX = 0.08, 0.15


def deformed(V: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    """A smooth deformation of the sphere: stretched along x and y, bent along z."""
    X = V * np.array([a, b, 1.0])
    X[:, 2] += c * np.sin(2 * V[:, 0])
    return X


@pytest.fixture(scope="module")
def sphere():
    return shapes.icosphere(2)


@pytest.fixture(scope="module")
def collection(sphere):
    """The reference sphere and two deformations, one layout on all (no iteration)."""
    V, F = sphere
    ref = TriMesh(V, F).normalized()
    others = [
        TriMesh(deformed(V, *p), F).normalized() for p in ((1.4, 0.9, 0.15), (0.8, 1.3, -0.2))
    ]
    _, emb = embed_cage(ref, *cube_cage(k=1, samples_per_arc=1, fit_to=ref.V), False)
    none = OptimizerConfig(iterations=0)
    pairs = common_collection(emb, others, none, none, keep_orientation=True)
    embeddings = [pairs[0].a, *(p.b for p in pairs)]
    sizes = sizes_fitted_to_quad_count(embeddings[0].layout, mean_arc_lengths(embeddings), QUADS)
    return [ref, *others], embeddings, compatible_quads(embeddings, sizes)


def test_collection_quads_share_connectivity_and_are_valid(collection):
    meshes, _, quads = collection
    assert len(quads) == 3
    for q, mesh in zip(quads, meshes):
        np.testing.assert_array_equal(q.Q, quads[0].Q)
        np.testing.assert_array_equal(q.quad_patch, quads[0].quad_patch)
        c = quad_checks(q, mesh)
        assert c["closed"] and c["manifold"] and c["euler"] == 2
        assert c["inverted"] == 0 and c["flipped"] == 0, c


def test_quad_vertices_of_a_similar_copy_are_the_same_points(sphere):
    """B is A moved and scaled: after normalization the same surface, so the quad vertices of B
    are the true images of A's. (Not turned: a sphere matches itself turned, and the alignment
    cannot tell.)"""
    V, F = sphere
    a, b = TriMesh(V, F).normalized(), TriMesh(2.5 * V + 1.0, F).normalized()
    _, emb = embed_cage(a, *cube_cage(k=1, samples_per_arc=1, fit_to=a.V), False)
    none = OptimizerConfig(iterations=0)
    pair = common_layout(emb, b, None, none, none, align_surfaces(a, b, rotation=np.eye(3)))
    sizes = sizes_fitted_to_quad_count(pair.a.layout, mean_arc_lengths([pair.a, pair.b]), QUADS)
    qa, qb = compatible_quads([pair.a, pair.b], sizes)
    assert same_connectivity(a, b)
    assert truth_errors(qa, qb, a, b).max() < 1e-3


def test_quad_vertices_of_a_deformation_are_near_their_true_images(collection):
    meshes, _, quads = collection
    for k in (1, 2):
        err = truth_errors(quads[0], quads[k], meshes[0], meshes[k])
        assert err.mean() < DEFORMED_MEAN and err.max() < DEFORMED_MAX, (err.mean(), err.max())


def test_sizes_of_another_layout_are_refused(collection, sphere):
    _, embeddings, quads = collection
    ref = TriMesh(*sphere).normalized()
    _, emb = embed_cage(ref, *cube_cage(k=2, samples_per_arc=1, fit_to=ref.V), False)
    with pytest.raises(LayoutError, match="not one layout"):
        carry_sizes(quads[0].sizes, emb.layout)
    with pytest.raises(LayoutError, match="do not share their faces: no ground truth"):
        V, F = shapes.icosphere(1)
        truth_errors(quads[0], quads[1], ref, TriMesh(V, F).normalized())


# ---------------------------------------------------------------------- command line
@pytest.fixture(scope="module")
def files(tmp_path_factory, sphere):
    d = tmp_path_factory.mktemp("compatible")
    V, F = sphere
    write_mesh(d / "s0.obj", V, F)
    write_mesh(d / "s1.obj", deformed(V, 1.4, 0.9, 0.15), F)
    write_mesh(d / "s2.obj", deformed(V, 0.8, 1.3, -0.2), F)
    write_mesh(d / "torus.obj", *shapes.torus(20, 10))
    save_cage(d / "cube.obj", *cube_cage(k=1, samples_per_arc=1, fit_to=V))
    save_cage(d / "triangles.obj", *split_into_triangles(*cube_cage(k=1, fit_to=V)))
    return d


def command(files, name, out, *b, extra=("--quads", QUADS), layout="cube.obj"):
    return (
        name,
        "--mesh-a",
        files / "s0.obj",
        "--mesh-b",
        *(files / x for x in b),
        "--layout",
        files / layout,
        "--out",
        out,
        "--iterations",
        0,
        "--keep-orientation",
        *(["--no-picture"] if name == "correspond" else []),
        *extra,
    )


def read_quads(path):
    V, polys = read_obj_polygons(path, LayoutError, "quad mesh")
    return V, np.array(polys)


def test_cli_correspond_writes_compatible_quads_and_their_error(files, tmp_path, capsys):
    out = tmp_path / "pair"
    code, err = cli(capsys, *command(files, "correspond", out, "s1.obj"))
    assert code == 0, err
    (_, Qa), (_, Qb) = read_quads(out / "quads_a.obj"), read_quads(out / "quads_b.obj")
    np.testing.assert_array_equal(Qa, Qb)
    for name in ("quads_a.obj", "quads_b.obj"):
        side = read_sidecar(out / name)
        assert side["chords"]["num_quads"] == len(Qa)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["quads"]["identical_connectivity"]
    assert summary["quads"]["checks"]["b"]["inverted"] == 0
    truth = summary["truth"]
    assert truth["kind"] == "same connectivity"
    assert truth["quad_vertices"]["mean"] < DEFORMED_MEAN
    assert truth["quad_vertices"]["count"] == summary["quads"]["num_vertices"]
    # without a size option: no quads, and a rerun removes the earlier ones
    code, err = cli(capsys, *command(files, "correspond", out, "s1.obj", extra=()))
    assert code == 0, err
    assert not (out / "quads_a.obj").exists()
    assert "quad_vertices" not in json.loads((out / "summary.json").read_text())["truth"]


def test_cli_collection_of_three(files, tmp_path, capsys):
    out = tmp_path / "three"
    code, err = cli(capsys, *command(files, "collection", out, "s1.obj", "s2.obj"))
    assert code == 0, err
    meshes = [read_quads(out / f"quads_{n}.obj") for n in ("a", "b1", "b2")]
    for _, Q in meshes[1:]:
        np.testing.assert_array_equal(Q, meshes[0][1])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["names"] == ["a", "b1", "b2"]
    for c in summary["quads"]["checks"].values():
        assert c["closed"] and c["manifold"] and c["inverted"] == 0 and c["flipped"] == 0
    assert set(summary["truth"]) == {"b1", "b2"}
    assert summary["truth"]["b1"]["quad_vertices"]["mean"] < DEFORMED_MEAN


@pytest.mark.parametrize(
    "name, b, extra, message",
    [
        (
            "collection",
            ("s1.obj", "s2.obj"),
            ("--quads", QUADS, "--layout", "triangles.obj"),
            "patch 0 has 3 corners",
        ),
        (
            "collection",
            ("s1.obj", "torus.obj"),
            ("--quads", QUADS),
            "genus 0 and .* genus 1: one layout cannot be embedded on both",
        ),
        ("collection", ("s1.obj", "s1.obj"), ("--quads", QUADS), "a surface is given twice"),
        ("collection", ("s1.obj",), (), "one of the arguments --edge-length --quads"),
        ("correspond", ("s1.obj",), ("--quads", 0), "--quads: .*0"),
        (
            "correspond",
            ("s1.obj",),
            ("--quads", 10**12, "--max-memory", "1G"),
            "--quads 1000000000000 needs about .* over the limit of 1.0 GB",
        ),
        ("correspond", ("s1.obj",), ("--same-grids-as", "q_other.obj"), "written for another mesh"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(files, tmp_path, capsys, name, b, extra, message):
    if "q_other.obj" in extra:
        # the quads of the layout on a finer sphere (other faces), offered as A's grids
        write_mesh(tmp_path / "fine.obj", *shapes.icosphere(3))
        other = ("--embedding", files / "cube.obj", "--out", tmp_path / "q_other.obj")
        code, err = cli(capsys, "quads", "--mesh", tmp_path / "fine.obj", *other, "--quads", QUADS)
        assert code == 0, err
        extra = ("--same-grids-as", tmp_path / "q_other.obj")
    layout = "cube.obj"
    if "--layout" in extra:  # another layout file
        layout, extra = extra[-1], extra[:-2]
    code, err = cli(capsys, *command(files, name, tmp_path / "out", *b, extra=extra, layout=layout))
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("layoutopt")
    assert re.search(message, err), err


# ---------------------------------------------------------------------- pipeline
@pytest.mark.slow
def test_pipeline_plans_a_collection_and_gives_pairs_their_quads(tmp_path):
    """A ``collections:`` entry is a job of the dry run, with the reference's layout and every
    shape's mesh; the pair's correspond job writes compatible quads; a bad entry fails in one
    line at parse time."""
    from test_pipeline import snakemake, tiny_config

    for name in ("config", "pipeline", "envs", "report", "evaluation"):
        (tmp_path / name).symlink_to(ROOT / name)
    cfg = tiny_config(tmp_path / "results")
    cfg["shapes"]["egg"] = {
        "source": "builtin:noisy_sphere",
        "faces": 800,
        "layout": {"method": "cube", "k": 1},
    }
    cfg["collections"] = {"three": {"reference": "ball", "shapes": ["box", "egg"], "quads": 150}}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    out = snakemake("-n", "-p", "--configfile", "c.yaml", cwd=tmp_path).stdout
    assert "layoutopt collection --mesh-a" in out and "collections/three/summary.json" in out
    assert re.search(r"layoutopt correspond .* --quads 150", out), out
    cfg["collections"]["three"]["shapes"] = ["box", "ball"]
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(cfg))
    proc = snakemake("-n", "--configfile", "bad.yaml", cwd=tmp_path, check=False)
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines() == [
        "config: collections.three: the reference 'ball' is among its shapes"
    ]


def test_report_tables_show_the_compatible_quads(tmp_path):
    from pipeline.report import collections_markdown, pairs_markdown

    checks = {"closed": True, "manifold": True, "inverted": 0, "flipped": 1}
    quads = {
        "num_quads": 216,
        "identical_connectivity": True,
        "checks": {"a": checks, "b1": checks, "b2": checks},
    }
    truth = {"mean": 0.01, "p95": 0.02, "max": 0.03, "count": 218}
    (tmp_path / "three").mkdir()
    (tmp_path / "three" / "summary.json").write_text(
        json.dumps(
            {
                "mesh_a": "r/ball/mesh.obj",
                "mesh_b": ["r/box/mesh.obj", "r/egg/mesh.obj"],
                "names": ["a", "b1", "b2"],
                "notes": [],
                "quads": quads,
                "truth": {"b2": {"kind": "same connectivity", "quad_vertices": truth}},
            }
        )
    )
    row = collections_markdown([tmp_path / "three" / "summary.json"]).splitlines()[-1]
    assert row.startswith("| three | ball | box, egg | 216 quads, identical connectivity")
    assert "egg: 0.0100 / 0.0200 / 0.0300" in row and "inverted/flipped 0/1, 0/1, 0/1" in row
    pair = {
        "mesh_a": "r/ball/mesh.obj",
        "mesh_b": "r/box/mesh.obj",
        "alignment": {"method": "icp", "error": 0.01},
        "iterations": [3, 3],
        "segments": 3,
        "notes": [],
    }
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "summary.json").write_text(json.dumps(pair))  # before compatible quads
    assert (
        pairs_markdown([tmp_path / "p" / "summary.json"])
        .splitlines()[-1]
        .endswith("| 3 | - | - | - |")
    )


def test_point_geodesics_of_the_evaluation_are_great_circle_arcs():
    from evaluation.compatible_quads import point_geodesics
    from layoutopt.surface.points import locate

    mesh = TriMesh(*shapes.icosphere(4))
    rng = np.random.default_rng(0)
    X = rng.normal(size=(8, 3))
    Y = X + 0.2 * rng.normal(size=(8, 3))
    X, Y = (P / np.linalg.norm(P, axis=1, keepdims=True) for P in (X, Y))
    Y[0] = X[0]  # the same point: the same face split twice
    on = [locate(mesh, P, eps=0.0)[0] for P in (X, Y)]
    Xs, Ys = (np.einsum("kj,kjd->kd", p.bary, mesh.V[mesh.F[p.face]]) for p in on)
    d = point_geodesics(mesh, Xs, Ys)
    arc = np.arccos(np.clip((X * Y).sum(1), -1, 1))
    np.testing.assert_allclose(d, arc, atol=2e-3)
