"""Integer-grid quad extraction: counts, topology, points on the surface, welded arcs, chord
integers, output files, the uniform-weight fallback, the command line, bad input; round trips on
the bunny (slow)."""

import dataclasses
import json

import igl
import numpy as np
import pytest
import pyvista as pv
import torch
from quad_cases import cube_quads
from scipy.spatial import cKDTree

from evaluation.cases import bunny_mesh
from layoutopt.cli import main
from layoutopt.embedding.embedding import embed_cage, mesh_fingerprint
from layoutopt.energy.patch_system import PatchSystem
from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.io import read_obj_polygons, write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.chords import arc_chords
from layoutopt.layout.init.auto import auto_layout
from layoutopt.layout.init.base_complex import layout_from_quad_mesh
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.layout.init.quadriflow import quadriflow_cage
from layoutopt.layout.layout import Layout
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.quads.extract import extract_quads, sidecar_path
from layoutopt.quads.sizes import (
    chord_sizes,
    embedded_arc_lengths,
    sizes_for_quad_count,
    sizes_from_quad_layout,
)
from layoutopt.start.validate import cage_conflicts
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.shapes import builtin, rounded_cube


@pytest.fixture(scope="module")
def cube_case():
    """A cube layout (8 corners, 12 arcs, 6 patches) on the built-in rounded cube."""
    mesh = TriMesh(*builtin("rounded_cube"), name="rounded cube").normalized()
    layout, emb = embed_cage(mesh, *cube_cage(1, fit_to=mesh.V), transform=False)
    return mesh, emb


def diagonal(mesh) -> float:
    return float(np.linalg.norm(mesh.V.max(axis=0) - mesh.V.min(axis=0)))


def surface_distance(P, mesh) -> np.ndarray:
    d2, _, _ = igl.point_mesh_squared_distance(P, mesh.V, mesh.F)
    return np.sqrt(d2)


def scaled_jacobian(V, Q) -> np.ndarray:
    cells = np.hstack([np.full((len(Q), 1), 4), Q]).ravel()
    pm = pv.PolyData(V, cells).cell_quality("scaled_jacobian")
    return np.asarray(pm.cell_data["scaled_jacobian"])


def quad_edges(Q) -> set:
    qm = QuadMesh(np.zeros((Q.max() + 1, 3)), Q)
    return set(map(tuple, qm.edges.tolist()))


# ---------------------------------------------------------------------- counts and topology
def test_cube_layout_with_four_per_chord(cube_case):
    mesh, emb = cube_case
    qe = extract_quads(emb, chord_sizes(emb.layout, [4, 4, 4]))
    qm = QuadMesh(qe.V, qe.Q)
    assert (qm.num_quads, qm.num_vertices, qm.euler_characteristic) == (96, 98, 2)
    assert qm.valence_histogram() == {3: 8} and qe.stats["irregular_valence"] == {3: 8}
    assert (np.bincount(qe.quad_patch) == 16).all()
    assert qe.stats["quads"] == 96 and len(qe.fallback_patches) == 0


def test_torus_grid_has_euler_zero_and_no_irregular_vertex(torus_grid):
    layout, emb = torus_grid
    _, C = arc_chords(layout)
    qe = extract_quads(emb, chord_sizes(layout, np.full(C, 3)))
    qm = QuadMesh(qe.V, qe.Q)
    assert qm.euler_characteristic == 0 and qm.genus == 1
    assert len(qm.irregular) == 0
    assert qm.num_quads == 9 * layout.num_patches


@pytest.mark.parametrize("case", ["cube", "torus", "sphere"])
def test_every_vertex_on_the_surface_and_no_repeated_vertex(
    case, cube_case, torus_grid, sphere_cube
):
    emb = {"cube": cube_case[1], "torus": torus_grid[1], "sphere": sphere_cube[1]}[case]
    _, C = arc_chords(emb.layout)
    sizes = np.random.default_rng(1).integers(1, 7, C)
    qe = extract_quads(emb, chord_sizes(emb.layout, sizes))
    diag = diagonal(emb.mesh)
    assert surface_distance(qe.V, emb.mesh).max() < 1e-9 * diag
    S = np.sort(qe.Q, axis=1)
    assert (S[:, 1:] != S[:, :-1]).all()
    # Welded: no two vertices at the same place (a seam would leave doubles).
    pairs = cKDTree(qe.V).query_pairs(1e-6 * diag)
    assert not pairs


def test_each_chord_integer_is_honoured(cube_case):
    mesh, emb = cube_case
    lay = emb.layout
    cs = chord_sizes(lay, [2, 3, 5])
    qe = extract_quads(emb, cs)
    edges = quad_edges(qe.Q)
    chord, _ = arc_chords(lay)
    corner_pos = emb.node_positions()[qe.vertex_node]
    for a, chain in enumerate(qe.arc_vertices):
        assert len(chain) == cs.sizes[chord[a]] + 1
        assert all(tuple(sorted(e)) in edges for e in zip(chain[:-1], chain[1:]))
        ends = np.searchsorted(qe.vertex_node, lay.arcs[a][[0, -1]])
        assert chain[[0, -1]].tolist() == ends.tolist()
    np.testing.assert_allclose(qe.V[: len(qe.vertex_node)], corner_pos, atol=1e-12)
    np.testing.assert_array_equal(np.bincount(qe.quad_patch), cs.patch_size.prod(axis=1))
    # Independent reading: the base complex of the quads is the cube layout again, with the
    # same grids (every corner has valence 3, so no patch merges).
    ql = layout_from_quad_mesh(qe.V, qe.Q)
    assert ql.counts["patches"] == 6 and ql.counts["corners"] == 8
    assert sorted(map(sorted, ql.patch_size.tolist())) == sorted(
        map(sorted, cs.patch_size.tolist())
    )


def test_arc_points_sit_at_arc_length_fractions(sphere_cube):
    layout, emb = sphere_cube
    chord, C = arc_chords(layout)
    cs = chord_sizes(layout, [3, 4, 5])
    qe = extract_quads(emb, cs)
    for a, P in enumerate(emb.arc_polylines()):
        seg = np.diff(P, axis=0)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(seg, axis=1))])
        k = cs.sizes[chord[a]]
        for j, v in enumerate(qe.arc_vertices[a][1:-1], 1):
            # Arc-length position of the point on the geodesic polyline (its closest piece).
            X = qe.V[v]
            t = np.clip(((X - P[:-1]) * seg).sum(1) / (seg * seg).sum(1), 0, 1)
            d = np.linalg.norm(P[:-1] + t[:, None] * seg - X, axis=1)
            i = int(np.argmin(d))
            assert d[i] < 1e-9
            assert s[i] + t[i] * (s[i + 1] - s[i]) == pytest.approx(j * s[-1] / k, abs=1e-7)


def test_quads_face_outward_and_are_not_inverted(cube_case):
    mesh, emb = cube_case
    qe = extract_quads(emb, chord_sizes(emb.layout, [4, 5, 7]))
    P = qe.V[qe.Q]
    normal = np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1])
    _, face, _ = igl.point_mesh_squared_distance(P.mean(axis=1), mesh.V, mesh.F)
    assert ((normal * mesh.face_normals[face]).sum(axis=1) > 0).all()
    # Verdict's scaled Jacobian (pyvista), an independent quality measure.
    assert scaled_jacobian(qe.V, qe.Q).min() > 0.5


# ---------------------------------------------------------------------- files
def test_save_writes_the_file_coordinates_and_the_sidecar(tmp_path):
    V0, F0 = rounded_cube(10)
    V0 = 3.0 * V0 + [1.0, -2.0, 0.5]
    mesh = TriMesh(V0, F0).normalized()
    _, emb = embed_cage(mesh, *cube_cage(1, fit_to=V0), transform=True)
    qe = extract_quads(emb, chord_sizes(emb.layout, [3, 3, 3]))
    side = qe.save(tmp_path / "q.obj")
    assert side == sidecar_path(tmp_path / "q.obj") == tmp_path / "q.quads.json"
    V, polys = read_obj_polygons(tmp_path / "q.obj")
    # Faces are written grouped by patch, which they already are.
    np.testing.assert_array_equal(np.array(polys), qe.Q)
    np.testing.assert_allclose(V, mesh.transform.invert(qe.V), rtol=0, atol=1e-12)
    d2, _, _ = igl.point_mesh_squared_distance(V, V0, F0)
    assert np.sqrt(d2).max() < 1e-9 * np.linalg.norm(V0.max(0) - V0.min(0))
    data = json.loads(side.read_text())
    assert data["format"] == "layoutopt-quads" and data["quads"] == 54
    assert data["quad_patch"] == qe.quad_patch.tolist()
    assert [c["size"] for c in data["chords"]["chords"]] == [3, 3, 3]
    assert data["mesh_fingerprint"] == mesh_fingerprint(mesh)


# ---------------------------------------------------------------------- fallback
def test_uniform_weights_give_tutte_averages(sphere_cube):
    _, emb = sphere_cube
    ov = build_overlay(emb)
    ps = PatchSystem(ov.F, ov.patch_of_face, ov.corner_mask, num_patches=6)
    uv = ps.harmonic_map(torch.from_numpy(ov.V), weights="uniform").uv.numpy()
    # Each interior copy is the average of its neighbours (Tutte's embedding).
    fc = ps.face_copies
    e = np.unique(np.sort(np.concatenate([fc[:, [0, 1]], fc[:, [1, 2]], fc[:, [2, 0]]]), 1), axis=0)
    nbr_sum = np.zeros_like(uv)
    np.add.at(nbr_sum, e[:, 0], uv[e[:, 1]])
    np.add.at(nbr_sum, e[:, 1], uv[e[:, 0]])
    deg = np.bincount(e.ravel(), minlength=len(uv))
    inner = ps.interior
    np.testing.assert_allclose(uv[inner], nbr_sum[inner] / deg[inner, None], atol=1e-12)
    cot = ps.harmonic_map(torch.from_numpy(ov.V)).uv.numpy()
    assert np.abs(cot[inner] - uv[inner]).max() > 1e-6  # a different map
    with pytest.raises(ValueError, match="weights must be 'cotangent' or 'uniform'"):
        ps.harmonic_map(torch.from_numpy(ov.V), weights="mean value")


def test_patches_whose_cotangent_map_flips_fall_back_to_uniform_weights(cube_case, monkeypatch):
    _, emb = cube_case
    sizes = chord_sizes(emb.layout, [4, 4, 4])
    real = PatchSystem.harmonic_map
    broken = {}

    def flipping(self, X, min_side=0.02, geometry=None, weights="cotangent", **options):
        hm = real(self, X, min_side, geometry, weights, **options)
        if weights == "cotangent":
            # Mirror the interior of patch 2 across its middle: its triangles flip.
            uv = hm.uv.clone()
            sel = torch.from_numpy(
                np.isin(np.arange(len(uv)), self.interior) & (self.copy_patch == 2)
            )
            uv[sel, 0] = hm.W[2] - uv[sel, 0]
            broken["faces"] = int(sel.sum())
            hm = dataclasses.replace(hm, uv=uv)
        return hm

    monkeypatch.setattr(PatchSystem, "harmonic_map", flipping)
    qe = extract_quads(emb, sizes)
    assert broken["faces"] > 0
    assert qe.fallback_patches.tolist() == [2] and qe.stats["fallback_patches"] == 1
    assert qe.stats["flipped_uv_faces"] > 0
    assert surface_distance(qe.V, emb.mesh).max() < 1e-9 * diagonal(emb.mesh)
    assert scaled_jacobian(qe.V, qe.Q).min() > 0


# ---------------------------------------------------------------------- bad input
def test_invalid_embedding_is_refused(cube_case):
    _, emb = cube_case
    ov = dataclasses.replace(build_overlay(emb), is_valid=False, reason="arcs 1 and 4 cross")
    with pytest.raises(EmbeddingError, match="^invalid embedding: arcs 1 and 4 cross$"):
        extract_quads(emb, chord_sizes(emb.layout, [2, 2, 2]), overlay=ov)


def test_sizes_of_another_layout_are_refused(cube_case, torus_grid):
    layout, _ = torus_grid
    _, C = arc_chords(layout)
    with pytest.raises(LayoutError, match=r"made for another layout \(24 arcs, 12 patches; this"):
        extract_quads(cube_case[1], chord_sizes(layout, np.ones(C, int)))
    # Same counts, patches in another order: the grids do not fit.
    Vc, polys = cube_cage(1)
    other = Layout(len(Vc), polys[::-1])
    with pytest.raises(LayoutError, match="chord sizes were made for another layout"):
        extract_quads(cube_case[1], chord_sizes(other, [2, 3, 5]))


# ---------------------------------------------------------------------- command line
@pytest.fixture(scope="module")
def cli_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("quads_cli")
    V, F = rounded_cube(10)
    V = 2.0 * V + 1.0
    write_mesh(d / "m.obj", V, F)
    mesh = load_mesh(d / "m.obj")
    _, emb = embed_cage(mesh, *cube_cage(1, fit_to=V), transform=True)
    emb.save(d / "e.json")
    Vq, Q = cube_quads(3)
    lo, hi = V.min(axis=0), V.max(axis=0)
    write_mesh(d / "q0.obj", lo + (hi - lo) * Vq / 3.0, Q)
    (d / "tri.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n"
    )
    save_cage(d / "cube2.obj", *cube_cage(2, fit_to=V))
    return d


def test_cli_quads_from_a_quad_count(cli_files, tmp_path, capsys):
    out = tmp_path / "q.obj"
    args = ["quads", "--mesh", str(cli_files / "m.obj"), "--embedding", str(cli_files / "e.json")]
    assert main([*args, "--out", str(out), "--quads", "216", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "wrote" in text and "216 quads, 218 vertices, Euler characteristic 2" in text
    assert "8 of valence 3" in text and "3 chords" in text
    V, polys = read_obj_polygons(out)
    assert len(polys) == 216 and sidecar_path(out).is_file()
    assert main([*args, "--out", str(out), "--edge-length", "1000", "--quiet"]) == 0
    assert "6 quads, 8 vertices" in capsys.readouterr().out


def test_cli_same_grids_carry_integers_to_another_embedding_of_the_layout(
    cli_files, tmp_path, capsys
):
    # the pipeline's fair comparison: a resampled (renumbered) embedding of the same layout gets
    # the same patch grids and so the same quad and vertex counts
    from layoutopt.embedding.embedding import Embedding
    from layoutopt.embedding.resample import resample

    mesh = load_mesh(cli_files / "m.obj")
    resample(Embedding.load(cli_files / "e.json", mesh), 0.05).save(tmp_path / "r.json")
    m = str(cli_files / "m.obj")
    ours, other = tmp_path / "ours.obj", tmp_path / "other.obj"
    base = ["quads", "--mesh", m, "--quiet"]
    assert (
        main(
            [*base, "--embedding", str(cli_files / "e.json"), "--out", str(ours), "--quads", "150"]
        )
        == 0
    )
    args = [*base, "--embedding", str(tmp_path / "r.json"), "--out", str(other)]
    assert main([*args, "--same-grids-as", str(ours)]) == 0
    a, b = (json.loads(sidecar_path(x).read_text())["chords"] for x in (ours, other))
    assert a["patch_size"] == b["patch_size"] and a["num_quads"] == b["num_quads"]
    assert len(read_obj_polygons(ours)[1]) == len(read_obj_polygons(other)[1])
    capsys.readouterr()
    sidecar_path(ours).write_text("{}")
    assert main([*args, "--same-grids-as", str(ours)]) == 2
    assert "ours.quads.json: not a sidecar written by layoutopt quads" in capsys.readouterr().err


def test_cli_layout_from_quads_then_sizes_from_reproduce_the_quad_mesh(cli_files, tmp_path, capsys):
    cage = tmp_path / "cage.obj"
    m = str(cli_files / "m.obj")
    q0 = str(cli_files / "q0.obj")
    assert (
        main(
            [
                "layout",
                "--mesh",
                m,
                "--method",
                "from_quads",
                "--from-quads",
                q0,
                "--out",
                str(cage),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "54 quads, 8 irregular vertices (8 of valence 3)" in text
    assert "8 corners, 12 arcs, 6 patches, 3 chords" in text
    out = tmp_path / "q.obj"
    args = ["quads", "--mesh", m, "--embedding", str(cage), "--out", str(out), "--sizes-from", q0]
    assert main([*args, "--quiet"]) == 0
    V, polys = read_obj_polygons(out)
    qm, ref = QuadMesh(V, polys), QuadMesh(*cube_quads(3))
    assert (qm.num_quads, qm.num_vertices) == (ref.num_quads, ref.num_vertices)
    assert qm.valence_histogram() == ref.valence_histogram()
    # Thinned samples keep the corners and the grid sizes.
    assert (
        main(
            [
                "layout",
                "--mesh",
                m,
                "--method",
                "from_quads",
                "--from-quads",
                q0,
                "--spacing",
                "0.3",
                "--out",
                str(cage),
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main([*args, "--quiet"]) == 0
    assert "54 quads" in capsys.readouterr().out


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--sizes-from", "tri.obj"], "not a pure quad mesh: 4 triangles among 4 faces"),
        (["--sizes-from", "missing.obj"], "quad mesh file not found"),
        (["--sizes-from", "q0.obj", "--embedding", "cube2.obj"], "not the same layout"),
        (["--quads", "50", "--embedding", "missing.json"], "embedding file not found"),
    ],
)
def test_cli_quads_bad_input_gives_one_line_and_exit_2(cli_files, tmp_path, capsys, extra, message):
    args = ["quads", "--mesh", str(cli_files / "m.obj"), "--out", str(tmp_path / "q.obj")]
    extra = [str(cli_files / x) if x.endswith((".obj", ".json")) else x for x in extra]
    if "--embedding" not in extra:
        extra += ["--embedding", str(cli_files / "e.json")]
    assert main([*args, *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("layoutopt: error: ") and err.count("\n") == 1
    assert message in err
    assert not (tmp_path / "q.obj").exists()


def test_cli_quad_count_out_of_reach_is_one_line_and_the_nearer_count(cli_files, tmp_path, capsys):
    # the cube layout's counts 2 (ab + bc + ca): 6, then 10; on the tie the larger
    args = ["quads", "--mesh", str(cli_files / "m.obj"), "--embedding", str(cli_files / "e.json")]
    assert main([*args, "--out", str(tmp_path / "q.obj"), "--quads", "8", "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and "give 8 quads within 2%" in err
    assert err.rstrip().endswith("nearest counts 6 and 10; using 10")
    assert "10 quads" in out


def test_cli_size_options_are_exclusive_and_required(cli_files, capsys):
    args = ["quads", "--mesh", "m.obj", "--embedding", "e.json", "--out", "q.obj"]
    with pytest.raises(SystemExit) as exc:
        main([*args, "--quads", "10", "--edge-length", "0.1"])
    assert exc.value.code == 2 and "not allowed with argument" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2 and "one of the arguments" in capsys.readouterr().err


def test_cli_layout_from_quads_needs_the_quad_mesh(cli_files, tmp_path, capsys):
    m = str(cli_files / "m.obj")
    assert (
        main(["layout", "--mesh", m, "--method", "from_quads", "--out", str(tmp_path / "c.obj")])
        == 2
    )
    assert "--method from_quads needs --from-quads Q.obj" in capsys.readouterr().err
    args = ["layout", "--mesh", m, "--method", "from_quads", "--out", str(tmp_path / "c.obj")]
    assert main([*args, "--from-quads", str(cli_files / "tri.obj")]) == 2
    assert "not a pure quad mesh" in capsys.readouterr().err


# ---------------------------------------------------------------------- bunny (slow)
def same_structure(a: QuadMesh, b: QuadMesh) -> tuple:
    return (a.num_quads, a.num_vertices, a.valence_histogram()), (
        b.num_quads,
        b.num_vertices,
        b.valence_histogram(),
    )


@pytest.mark.slow
def test_bunny_round_trip_of_a_quadriflow_quad_mesh():
    """QuadriFlow, ~3,000 quads -> its base complex -> embedding -> extraction at its grid sizes.

    At this size QuadriFlow's base complex is degenerate (nearly every quad is a patch), which
    :func:`layout_from_quad_mesh` refuses by default: the check is lifted here. Some seeds fold
    quads over the bunny's ears, so that the embedded arcs cross; the first seed (from 3) whose
    embedding is valid is used.
    """
    mesh = bunny_mesh(20000)
    for seed in (3, 4, 5, 6):
        V0, P0 = quadriflow_cage(mesh.V, mesh.F, 3000, seed=seed, name="bunny")
        ql = layout_from_quad_mesh(V0, P0, max_patches_per_irregular=None)
        _, emb = embed_cage(mesh, ql.Vc, ql.polygons, transform=False)
        if build_overlay(emb).is_valid:
            break
    else:
        pytest.fail("no QuadriFlow seed gave a valid embedding of its base complex")
    qm0 = QuadMesh(V0, P0)
    c = ql.counts
    print(
        f"QuadriFlow seed {seed}: {c['quads']} quads, irregular {ql.irregular_valence}; base "
        f"complex: {c['patches']} patches, {c['corners']} corners, {c['arcs']} arcs"
    )
    assert 2500 <= qm0.num_quads <= 3500
    qe = extract_quads(emb, sizes_from_quad_layout(emb.layout, ql, embedded_arc_lengths(emb)))
    got, want = same_structure(QuadMesh(qe.V, qe.Q), qm0)
    assert got == want
    assert surface_distance(qe.V, mesh).max() < 1e-9 * diagonal(mesh)


@pytest.mark.slow
def test_bunny_round_trip_through_an_extracted_quad_mesh():
    """~150-patch QuadriFlow layout -> ~3,000 extracted quads -> their base complex -> embedding
    -> extraction at its grid sizes: the same quad mesh structure again."""
    mesh = bunny_mesh(6000)
    lay0, emb0 = embed_cage(
        mesh, *quadriflow_cage(mesh.V, mesh.F, 150, seed=0, name="bunny"), transform=False
    )
    q1 = extract_quads(emb0, sizes_for_quad_count(lay0, embedded_arc_lengths(emb0), 3000))
    qm1 = QuadMesh(q1.V, q1.Q)
    assert abs(qm1.num_quads - 3000) < 500
    ql = layout_from_quad_mesh(q1.V, q1.Q, spacing=0.03)
    c = ql.counts
    print(
        f"layout {lay0.num_patches} patches -> {qm1.num_quads} quads, irregular "
        f"{ql.irregular_valence} -> base complex {c['patches']} patches, {c['corners']} corners, "
        f"{c['arcs']} arcs"
    )
    # The base complex only merges patches (across corners of valence 4).
    assert c["patches"] <= lay0.num_patches and c["corners"] <= lay0.num_corners
    assert c["irregular"] == int((lay0.valence[lay0.is_corner] != 4).sum())
    _, emb1 = embed_cage(mesh, ql.Vc, ql.polygons, transform=False)
    q2 = extract_quads(emb1, sizes_from_quad_layout(emb1.layout, ql))
    got, want = same_structure(QuadMesh(q2.V, q2.Q), qm1)
    assert got == want
    # The corners are where the first extraction put them (projected onto the surface).
    d, _ = cKDTree(q1.V).query(q2.V[: len(q2.vertex_node)])
    assert d.max() < 1e-6 * diagonal(mesh)


@pytest.fixture(scope="module")
def optimized_bunny():
    """The bundled bunny at 6k faces with the default (automatic) layout, optimized at the
    default settings, extracted at about 3,700 quads."""
    mesh = bunny_mesh(6000)
    lay = auto_layout(
        mesh.V,
        mesh.F,
        patches=150,
        check=lambda Vc, polys: cage_conflicts(mesh, Vc, polys, transform=False),
    )
    _, emb = embed_cage(mesh, lay.Vc, lay.polygons, transform=False)
    opt = Optimizer(emb, OptimizerConfig())
    opt.run()
    emb = opt.result.embedding
    sizes = sizes_for_quad_count(emb.layout, embedded_arc_lengths(emb), 3700)
    return emb, extract_quads(emb, sizes)


@pytest.mark.slow
def test_optimized_bunny_extraction_succeeds(optimized_bunny):
    emb, qe = optimized_bunny
    qm = QuadMesh(qe.V, qe.Q)
    assert abs(qm.num_quads - 3700) < 400 and qm.euler_characteristic == 2
    assert surface_distance(qe.V, emb.mesh).max() < 1e-9 * diagonal(emb.mesh)
    print(f"{qm.num_quads} quads, fallback patches {qe.fallback_patches.tolist()}")


@pytest.mark.slow
def test_optimized_bunny_has_no_inverted_quad(optimized_bunny):
    _, qe = optimized_bunny
    assert scaled_jacobian(qe.V, qe.Q).min() > 0
